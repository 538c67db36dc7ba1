#!/usr/bin/env bash
# `make policies-lift`: retrains shipped policies (the Makefile's comment above the target says what and how long).
# BENCH (the inspo-bench executable) and the dataset paths come from the Makefile's environment.
set -euo pipefail
: "${BENCH:=.venv/bin/inspo-bench}"
OMP_NUM_THREADS=1 ${BENCH} train --task lift --policy drifting --minutes 35 --eval-every 0 --final-episodes 10 \
  --positives 8 --grouping chunk --option scale=group --option 'temperatures=[0.02,0.05,0.2,1.0]' \
  > results/train_lift_drifting.log 2>&1 & \
OMP_NUM_THREADS=1 ${BENCH} train --task lift --policy diffusion --batch 256 --minutes 40 --eval-every 2000 \
  --eval-episodes 3 --final-episodes 10 > results/train_lift_diffusion.log 2>&1 & wait

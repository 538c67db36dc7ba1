#!/usr/bin/env bash
# `make policies`: retrains shipped policies (the Makefile's comment above the target says what and how long).
# BENCH (the inspo-bench executable) and the dataset paths come from the Makefile's environment.
set -euo pipefail
: "${BENCH:=.venv/bin/inspo-bench}"
OMP_NUM_THREADS=1 ${BENCH} train --policy drifting --minutes 50 --eval-every 1500 --eval-episodes 5 \
  --final-episodes 20 > results/train_drifting.log 2>&1 & \
OMP_NUM_THREADS=1 ${BENCH} train --policy diffusion --batch 256 --minutes 50 --eval-every 3000 \
  --eval-episodes 3 --final-episodes 10 > results/train_diffusion.log 2>&1 & wait

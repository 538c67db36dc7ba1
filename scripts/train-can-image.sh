#!/usr/bin/env bash
# `make policies-can-image`: retrains shipped policies (the Makefile's comment above the target says what and how long).
# BENCH (the inspo-bench executable) and the dataset paths come from the Makefile's environment.
set -euo pipefail
: "${BENCH:=.venv/bin/inspo-bench}"
${BENCH} render-demos --suite can_image --workers 2
OMP_NUM_THREADS=1 ${BENCH} train --task can --obs image --policy drifting --minutes 125 --eval-every 1500 \
  --eval-episodes 3 --final-episodes 10 > results/train_can_image_drifting.log 2>&1
OMP_NUM_THREADS=1 ${BENCH} train --task can --obs image --policy diffusion --batch 256 --minutes 60 \
  --eval-every 3000 --eval-episodes 2 --final-episodes 6 --init-encoders inspo_bench/checkpoints/can_image_drifting.pt \
  --freeze-encoders > results/train_can_image_diffusion.log 2>&1

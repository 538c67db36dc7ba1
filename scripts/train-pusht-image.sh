#!/usr/bin/env bash
# `make policies-pusht-image`: retrains shipped policies (the Makefile's comment above the target says what and how long).
# BENCH (the inspo-bench executable) and the dataset paths come from the Makefile's environment.
set -euo pipefail
: "${BENCH:=.venv/bin/inspo-bench}"
STAGE1="results/ckpt_stage1"
${BENCH} render-demos --suite pusht_image --workers 2
OMP_NUM_THREADS=1 ${BENCH} train --task pusht --obs image --policy drifting --minutes 60 --eval-every 1000 \
  --eval-episodes 5 --final-episodes 20 --out ${STAGE1}/pusht_image_drifting.pt > results/train_pusht_image_drifting.log 2>&1 & \
OMP_NUM_THREADS=1 ${BENCH} train --task pusht --obs image --policy diffusion --batch 128 --minutes 60 \
  --eval-every 1000 --eval-episodes 3 --final-episodes 10 --out ${STAGE1}/pusht_image_diffusion.pt \
  > results/train_pusht_image_diffusion.log 2>&1 & wait
OMP_NUM_THREADS=1 ${BENCH} train --task pusht --obs image --policy drifting --minutes 50 --lr 2e-4 --eval-every 1000 \
  --eval-episodes 5 --final-episodes 20 --init ${STAGE1}/pusht_image_drifting.pt > results/train_pusht_image_drifting2.log 2>&1 & \
OMP_NUM_THREADS=1 ${BENCH} train --task pusht --obs image --policy diffusion --batch 128 --minutes 50 \
  --eval-every 1000 --eval-episodes 3 --final-episodes 10 --init ${STAGE1}/pusht_image_diffusion.pt \
  --out ${STAGE1}/pusht_image_diffusion2.pt > results/train_pusht_image_diffusion2.log 2>&1 & wait
OMP_NUM_THREADS=1 ${BENCH} train --task pusht --obs image --policy diffusion --batch 128 --minutes 45 --lr 2e-4 \
  --eval-every 1000 --eval-episodes 3 --final-episodes 10 --init ${STAGE1}/pusht_image_diffusion2.pt \
  > results/train_pusht_image_diffusion3.log 2>&1

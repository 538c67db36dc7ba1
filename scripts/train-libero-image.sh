#!/usr/bin/env bash
# `make policies-libero`: retrains shipped policies (the Makefile's comment above the target says what and how long).
# BENCH (the inspo-bench executable) and the dataset paths come from the Makefile's environment.
set -euo pipefail
: "${BENCH:=.venv/bin/inspo-bench}"
: "${LIBERO_DEMOS:=results/demos/libero_spatial_demos.npz}"
: "${LIBERO_DART:=results/demos/libero_spatial_dart.npz}"
LIBERO_TRAIN="--task libero_spatial --obs image --dataset ${LIBERO_DEMOS} --frame-every 4 --eval-every 0 --final-episodes 0"
LIBERO_TRAIN_DART="--task libero_spatial --obs image --dataset ${LIBERO_DART} --frame-every 4 --eval-every 0 --final-episodes 0 --also-frames libero_spatial_rendered --init-encoders results/ckpt/image_140.pt --freeze-encoders"
LIBERO_LOG="results/logs/train_libero.log"
mkdir -p results/ckpt results/logs
${BENCH} render-demos --suite libero_spatial --dataset ${LIBERO_DEMOS} --frame-every 4 --workers 2
${BENCH} train ${LIBERO_TRAIN} --policy drifting --minutes 25 --out results/ckpt/image_25.pt > ${LIBERO_LOG} 2>&1
${BENCH} train ${LIBERO_TRAIN} --policy drifting --minutes 60 --init results/ckpt/image_25.pt \
  --out results/ckpt/image_85.pt >> ${LIBERO_LOG} 2>&1
${BENCH} train ${LIBERO_TRAIN} --policy drifting --minutes 55 --lr 1.5e-4 --init results/ckpt/image_85.pt \
  --out results/ckpt/image_140.pt >> ${LIBERO_LOG} 2>&1
${BENCH} train ${LIBERO_TRAIN} --policy drifting --minutes 20 --lr 1e-4 --init results/ckpt/image_140.pt \
  --init-encoders results/ckpt/image_140.pt --freeze-encoders --out results/ckpt/image_160.pt >> ${LIBERO_LOG} 2>&1
${BENCH} train ${LIBERO_TRAIN} --policy flow --batch 256 --minutes 30 --init-encoders results/ckpt/image_140.pt \
  --freeze-encoders --out results/ckpt/flow_30.pt >> ${LIBERO_LOG} 2>&1
${BENCH} render-demos --suite libero_spatial --dataset ${LIBERO_DART} --frame-every 4 --workers 2
${BENCH} render-demos --suite libero_spatial_rendered --dataset ${LIBERO_DART} --frame-every 4 --workers 2
${BENCH} train ${LIBERO_TRAIN_DART} --policy drifting --minutes 40 --lr 1e-4 --init results/ckpt/image_160.pt \
  --out results/ckpt/image_dart.pt >> ${LIBERO_LOG} 2>&1
${BENCH} train ${LIBERO_TRAIN_DART} --policy drifting --minutes 25 --lr 1e-4 --init results/ckpt/image_dart.pt \
  --out results/ckpt/image_dart2.pt >> ${LIBERO_LOG} 2>&1
${BENCH} train ${LIBERO_TRAIN_DART} --policy drifting --minutes 30 --lr 5e-5 --init results/ckpt/image_dart2.pt \
  --out results/ckpt/image_dart3.pt >> ${LIBERO_LOG} 2>&1
${BENCH} train ${LIBERO_TRAIN_DART} --policy drifting --minutes 40 --lr 5e-5 --init results/ckpt/image_dart3.pt \
  --out inspo_bench/checkpoints/libero_spatial_drifting.pt >> ${LIBERO_LOG} 2>&1
${BENCH} train ${LIBERO_TRAIN_DART} --policy flow --batch 256 --minutes 30 --init results/ckpt/flow_30.pt \
  --out inspo_bench/checkpoints/libero_spatial_flow.pt >> ${LIBERO_LOG} 2>&1

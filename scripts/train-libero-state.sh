#!/usr/bin/env bash
# `make policies-libero-state`: retrains shipped policies (the Makefile's comment above the target says what and how long).
# BENCH (the inspo-bench executable) and the dataset paths come from the Makefile's environment.
set -euo pipefail
: "${BENCH:=.venv/bin/inspo-bench}"
: "${LIBERO_DEMOS:=results/demos/libero_spatial_demos.npz}"
: "${LIBERO_DART:=results/demos/libero_spatial_dart.npz}"
LIBERO_STATE="--task libero_spatial --obs state --policy drifting --dataset ${LIBERO_DEMOS} --eval-every 0 --final-episodes 10"
LIBERO_STATE_DART="--task libero_spatial --obs state --policy drifting --dataset ${LIBERO_DART} --eval-every 0 --final-episodes 0 --lr 1e-4"
mkdir -p results/ckpt results/logs
${BENCH} train ${LIBERO_STATE} --minutes 15 --out results/ckpt/state_15.pt > results/logs/train_libero_state.log 2>&1
${BENCH} train ${LIBERO_STATE} --minutes 30 --init results/ckpt/state_15.pt --out results/ckpt/state_45.pt \
  >> results/logs/train_libero_state.log 2>&1
${BENCH} train ${LIBERO_STATE} --minutes 22 --lr 1.5e-4 --init results/ckpt/state_45.pt --out results/ckpt/state_67.pt \
  >> results/logs/train_libero_state.log 2>&1
${BENCH} train ${LIBERO_STATE} --minutes 60 --lr 1e-4 --init results/ckpt/state_67.pt \
  --out results/ckpt/state_127.pt >> results/logs/train_libero_state.log 2>&1
${BENCH} train ${LIBERO_STATE_DART} --minutes 35 --init results/ckpt/state_127.pt --out results/ckpt/state_dart.pt \
  >> results/logs/train_libero_state.log 2>&1
${BENCH} train ${LIBERO_STATE_DART} --minutes 25 --init results/ckpt/state_dart.pt \
  --out inspo_bench/checkpoints/libero_spatial_state_drifting.pt >> results/logs/train_libero_state.log 2>&1

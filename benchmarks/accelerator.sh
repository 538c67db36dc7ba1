#!/usr/bin/env bash
# One prepared script for a machine with an accelerator (docs/latency.md, "Accelerator"): install the
# project's wheels offline, say what the device is, time every method on it and play a few real episodes
# there, everything written under one output folder. Runs unchanged on the CPU (DEVICE=cpu), which is how
# the tests run it on `smoke`.
#
#   benchmarks/accelerator.sh OUT                      # the GPU run: Push-T and Can on cuda
#   WHEELS=/path/to/wheels benchmarks/accelerator.sh OUT   # first install the wheels (no network needed)
#   DEVICE=cpu SUITES=smoke FAST=0 NP_SWEEP=2,4 PUSHT_SCENES=1 CAN_SCENES=0 benchmarks/accelerator.sh OUT
#
# Knobs (environment): DEVICE (cuda), WHEELS (a folder of wheels, built with `make accelerator-wheels`;
# unset: use the installed inspo-bench), SUITES (pusht can: which suites the bench times), FAST (1: also
# the --fast rows), NP_SWEEP (8,16,32,64,128,256), BENCH_SCENES / BENCH_STEPS / BENCH_REPS (2 / 8 / 2),
# PUSHT_SCENES / CAN_SCENES (10 / 6 INSPO N_p = 32 episodes on DEVICE into OUT/runs.db), WORKERS (1),
# METHODS (the bench's compared methods besides INSPO; unset: all, and guided-10,best-of-n on Can).
set -euo pipefail

OUT=${1:?usage: benchmarks/accelerator.sh OUT}
DEVICE=${DEVICE:-cuda}
SUITES=${SUITES:-pusht can}
FAST=${FAST:-1}
NP_SWEEP=${NP_SWEEP:-8,16,32,64,128,256}
BENCH_SCENES=${BENCH_SCENES:-2}
BENCH_STEPS=${BENCH_STEPS:-8}
BENCH_REPS=${BENCH_REPS:-2}
PUSHT_SCENES=${PUSHT_SCENES:-10}
CAN_SCENES=${CAN_SCENES:-6}
WORKERS=${WORKERS:-1}
HERE=$(cd "$(dirname "$0")/.." && pwd)

mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
exec > >(tee -a "$OUT/log.txt") 2>&1
STARTED=$(date +%s)
stage() { echo "== $(( $(date +%s) - STARTED )) s: $*" | tee -a "$OUT/stages.txt"; }

if [[ -n "${WHEELS:-}" ]]; then
  stage "install from $WHEELS (torch as preinstalled)"
  python3 -m venv --system-site-packages "$OUT/venv"
  "$OUT/venv/bin/python" -m pip install -q --no-index --find-links "$WHEELS" -r "$WHEELS/requirements.txt"
  "$OUT/venv/bin/python" -m pip install -q --no-index --no-deps --no-build-isolation -e "$HERE"
  BENCH="$OUT/venv/bin/inspo-bench"
  PYTHON="$OUT/venv/bin/python"
else
  BENCH=${BENCH:-$(command -v inspo-bench || echo "$HERE/.venv/bin/inspo-bench")}
  PYTHON=$(dirname "$BENCH")/python
fi

stage "device"
{ command -v nvidia-smi > /dev/null && nvidia-smi || echo "no nvidia-smi on this machine"; } > "$OUT/nvidia-smi.txt"
cat "$OUT/nvidia-smi.txt"
"$PYTHON" - "$DEVICE" > "$OUT/device.txt" <<'PY'
import platform
import sys

import torch

device = torch.device(sys.argv[1])
name = torch.cuda.get_device_name(device) if device.type == "cuda" else platform.processor() or platform.machine()
print(f"torch {torch.__version__}, python {platform.python_version()}, device {device}: {name}")
PY
cat "$OUT/device.txt"

fast=()
[[ "$FAST" == 1 ]] && fast=(--fast)
for suite in $SUITES; do
  if [[ "$suite" == can* ]]; then
    methods=(--methods "${METHODS:-guided-10,best-of-n}" --np-sweep 8,32)
  else
    methods=(--np-sweep "$NP_SWEEP" ${METHODS:+--methods "$METHODS"})
  fi
  stage "bench $suite on $DEVICE"
  "$BENCH" bench --suite "$suite" --device "$DEVICE" --scenes "$BENCH_SCENES" --steps "$BENCH_STEPS" \
    --reps "$BENCH_REPS" --workers 1 --throughput-scenes 1 "${methods[@]}" "${fast[@]}" --out "$OUT/bench_$suite"
done

DB="sqlite:///$OUT/runs.db"
first_suite=${SUITES%% *}
runs_suite=$([[ "$first_suite" == smoke ]] && echo smoke || echo pusht)
if (( PUSHT_SCENES > 0 )); then
  stage "INSPO N_p = 32 on $runs_suite, $PUSHT_SCENES scenes, $DEVICE"
  "$BENCH" run --suite "$runs_suite" --steerer inspo --np 32 --scenes "$PUSHT_SCENES" --device "$DEVICE" \
    --workers "$WORKERS" --db "$DB"
fi
if (( CAN_SCENES > 0 )); then
  stage "INSPO N_p = 32 on can, $CAN_SCENES scenes, $DEVICE"
  "$BENCH" run --suite can --steerer inspo --np 32 --scenes "$CAN_SCENES" --device "$DEVICE" \
    --workers "$WORKERS" --db "$DB"
fi
if (( PUSHT_SCENES + CAN_SCENES > 0 )); then
  "$BENCH" table --db "$DB" --format markdown --out "$OUT/runs_table.md"
fi
stage "done"

#!/usr/bin/env bash
# GPU smoke test: the `tiny` DAG's training and evaluation stages on CUDA.
# Copies this checkout to a scratch directory, sets `device: cuda` in its params.yaml, runs
# the data -> CLIP -> skills -> transfer -> evaluation chain of S-OnIS and BC-Z, checks that
# every torch stage logged `device: cuda`, and prints the measured time per stage group.
#   bash tools/gpu_smoke.sh [SCRATCH_DIR] [CORES]
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
WORK="${1:-$(mktemp -d /tmp/onis-gpu-smoke.XXXXXX)}"
CORES="${2:-4}"
PY="${PYTHON:-$ROOT/.venv/bin/python}"
BIN="$(dirname "$PY")"
"$PY" -c "import torch, sys; sys.exit(0 if torch.cuda.is_available() else 'gpu_smoke: torch sees no CUDA device')"
mkdir -p "$WORK"
(cd "$ROOT" && git ls-files -co --exclude-standard -z | xargs -0 cp --parents -P -t "$WORK")
cd "$WORK"
sed -i 's/^device: .*/device: cuda/' params.yaml
grep -q '^device: cuda' params.yaml
export PATH="$BIN:$PATH" PYTHONPATH="$WORK" XDG_CACHE_HOME="${XDG_CACHE_HOME:-$WORK/.xdg}" MUJOCO_GL="${MUJOCO_GL:-egl}" \
       HF_HUB_OFFLINE=1 ONIS_MLFLOW=0
TARGETS="results/eval/onis_s_onis_language.json results/eval/onis_s_onis_video.json results/eval/bcz_language.json results/eval/ceiling_s_onis.json"
start=$(date +%s)
"$BIN/snakemake" -j"$CORES" $TARGETS --config profile=tiny
echo "gpu_smoke: $TARGETS in $(( $(date +%s) - start )) s"
for log in results/logs/train_s_onis.log results/logs/train_transfer_s_onis.log results/logs/train_bcz.log \
           results/logs/evaluate_s_onis_language.log; do
    [ -f "$log" ] || { echo "gpu_smoke: missing $log"; exit 1; }
    grep -q "device: cuda" "$log" || { echo "gpu_smoke: $log did not run on CUDA"; exit 1; }
done
"$PY" -c "
import json; r = json.load(open('results/eval/onis_s_onis_language.json'))
print('gpu_smoke: S-OnIS language', {f\"K{s['K']} {s['level']}\": round(100 * s['score'], 1) for s in r['summary'] if s.get('score') is not None})"
"$PY" "$ROOT/tools/time_budget.py" --repo "$WORK" --profile tiny || true
echo "gpu_smoke: ok ($WORK)"

#!/usr/bin/env bash
# One prepared run of the CUDA checks for a session that is lent a GPU (device tool): the same
# code on cuda:0, its results next to the CPU baseline measured in the same call.
#   bash bench/cuda_check.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-${OUT:-bench/results/cuda}}
mkdir -p "$OUT"
python -m pip install -q -e '.[test]' 2>/dev/null || true
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv | tee "$OUT/gpu.txt"
# correctness on the GPU: the scenes validate against the closed form and exit 1 if not converged
python -m scenes.cantilever --device cuda:0 --segments 100 --phi-deg 135 --load 10 --json "$OUT/cantilever_cuda.json" --quiet
python -m scenes.buckling --device cuda:0 --json "$OUT/buckling_cuda.json" --quiet
python -m scenes.deflection_sweep --device cuda:0 --json "$OUT/sweep_cuda.json" --quiet
# speed: GPU and CPU in the same call
python -m bench.scaling --quick --device cuda:0 --json "$OUT/scaling_cuda.json" --plot "$OUT/scaling_cuda.png"
python -m bench.scaling --quick --device cpu --json "$OUT/scaling_cpu.json" --plot "$OUT/scaling_cpu.png"
python - "$OUT" <<'PY'
import json, sys
out = sys.argv[1]
for name in ("cantilever_cuda", "buckling_cuda", "sweep_cuda"):
    d = json.load(open(f"{out}/{name}.json"))
    keys = [k for k in ("converged", "tip_angle_deg", "error", "critical_load_eigen", "max_error_tip_angle_deg") if k in d]
    print(name, {k: d[k] for k in keys})
for dev in ("cuda", "cpu"):
    d = json.load(open(f"{out}/scaling_{dev}.json"))
    print(dev, [(b["rods"], round(b["wall_time_s"], 3)) for b in d["batch"]])
PY

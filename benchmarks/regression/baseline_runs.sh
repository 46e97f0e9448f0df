#!/usr/bin/env bash
# The regression baseline's four runs (CPU), into OUT/<run>/: what "results unchanged" is
# checked against (compare_runs.py BASE NEW).  Run from the repository root of the checkout
# to measure, with its environment active:
#     bash benchmarks/regression/baseline_runs.sh out/regression_new
set -euo pipefail
OUT=${1:?usage: baseline_runs.sh OUT}
mkdir -p "$OUT"
run() { name=$1; shift; python -m warpvofdp "$@" --no-rrd --quiet --overwrite --device cpu --out "$OUT/$name" \
        > "$OUT/$name.log" 2>&1; echo "$name done"; }
run duct cases/duct_flow.py --set resolution=20
run bubble cases/single_bubble.py --set resolution=10 --end-time 0.05
run bed cases/fixed_bed.py
run susp cases/single_bubble.py --set resolution=10 --set particles=4000 --end-time 0.01 --set field_interval=0.005

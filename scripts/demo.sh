#!/usr/bin/env bash
# The main job, on a fresh machine: create .venv if missing, install, run the ROS 2 node graph (road,
# controller, plant, recorder; lockstep) on the ride swell at 50 km/h for the paper's four cases, each
# recorded to bags/, then compute the paper's Table 2/3 comparison and Figures 5/6 from the bags.
#   scripts/demo.sh [DURATION_S]      (default 4 s of simulated time per case)
set -euo pipefail
EXTRAS=""
source "$(dirname "$0")/_venv.sh"
duration="${1:-4}"
stamp="$(date +%Y%m%d-%H%M%S)"
bags=()
for case in passive seat suspension both; do
    bag="bags/swell_${stamp}_${case}"
    echo "== graph run: swell, case ${case}, ${duration} s -> ${bag}" >&2
    .venv/bin/sava graph --model lumped --road swell --case "$case" --controller lyapunov \
        --duration "$duration" --mode lockstep --bag "$bag" --quiet
    bags+=("$bag")
done
out="out/demo_${stamp}"
echo "== analysis of the recorded runs -> ${out}" >&2
.venv/bin/sava analyze "${bags[@]}" --cases passive seat suspension both --road swell --out "$out"
echo
echo "Recorded bags: ${bags[*]}"
echo "Report (tables): ${out}/report.md"
echo "Figures:         ${out}/*.png"

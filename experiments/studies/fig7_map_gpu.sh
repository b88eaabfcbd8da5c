#!/usr/bin/env bash
# The Fig. 7 map on one GPU, in the pre-registered fallback order (docs/research/fig7-map.md §3):
# the whole map; if the loop would not fit the time left, the T = 1001 variants; then the
# PyBrain-pole T = 1001 variants. Usage: bash experiments/studies/fig7_map_gpu.sh OUT [SECONDS]
set -u
out=$1; budget=${2:-380}; start=$SECONDS
indices() {  # the design's variant indices whose name matches the regex $1
  python3 -c "import re; from experiments.studies.fig7_design import design; print(','.join(
    str(v['index']) for v in design() if re.search(r'$1', v['name'])))"
}
attempt() {  # attempt NAME VARIANTS: run the map if its loop fits what is left (minus 100 s)
  local left=$((budget - (SECONDS - start) - 100))
  echo "[gpu] $1: ${left} s for the loop"
  python3 -m experiments.studies.fig7_map --variants "$2" --step-unroll 32 --fig8-grid 0 \
    --no-progress --max-run-seconds "$left" --out "$out/$1"
}
attempt map all && exit 0
[ $? = 3 ] || exit 1
attempt t1001 "$(indices 'T1001$')" && exit 0
[ $? = 3 ] || exit 1
attempt pybrain_t1001 "$(indices '^pybrain/.*T1001$')"

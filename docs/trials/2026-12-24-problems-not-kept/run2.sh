#!/usr/bin/env bash
# usage: run2.sh OUT ROUNDS SIZE binA binB ; both methods, frames 4, as benches/frames.sh
out=$1; rounds=$2; size=$3; shift 3
cd /work/main
for r in $(seq 1 $rounds); do
  for bin in "$@"; do
    for t in 1 2; do
      RAYON_NUM_THREADS=$t $bin render --scene benches/scenes/grid-$size.toml --method certificate-elimination,guarded-active --frames 4 --budget 2 --scale 1 --out /tmp/ab5/r --force > /dev/null
      echo "$r $(basename $bin) $t $(tail -n +2 /tmp/ab5/r/timings.csv | awk -F, '{printf "%s%s:%.1f ", substr($1,1,1), $3, $4/1e3}')"
    done
  done
done > $out

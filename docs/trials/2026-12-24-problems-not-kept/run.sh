#!/usr/bin/env bash
# usage: run.sh OUT ROUNDS SIZE binA binB
out=$1; rounds=$2; size=$3; shift 3
cd /work/main
for r in $(seq 1 $rounds); do
  for bin in "$@"; do
    for t in 1 2; do
      RAYON_NUM_THREADS=$t $bin render --scene benches/scenes/grid-$size.toml --method certificate-elimination --frames 6 --budget 2 --scale 1 --out /tmp/ab5/r --force > /dev/null
      echo "$r $(basename $bin) $t $(tail -n +2 /tmp/ab5/r/timings.csv | cut -d, -f4 | awk '{printf "%.1f ", $1/1e3}')"
    done
  done
done > $out

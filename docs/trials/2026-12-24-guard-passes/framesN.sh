#!/bin/bash
# usage: framesN.sh bin threads GRID (e.g. 1024x1024) -> batch ms per frame for elimination, four frames, on benches/scenes/grid-GRID.toml
b=$1; t=$2; o=/tmp/f65-$$
RAYON_NUM_THREADS=$t $b render --scene benches/scenes/grid-$3.toml --method certificate-elimination --frames 4 --budget 2 --scale 1 --out $o --force > /dev/null 2>&1
awk -F, 'NR==1{for(i=1;i<=NF;i++)h[$i]=i;next}{printf "%.1f ", $h["batch_us"]/1e3}' $o/timings.csv; echo
rm -rf $o

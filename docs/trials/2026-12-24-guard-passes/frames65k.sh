#!/bin/bash
# usage: frames65k.sh bin threads -> batch ms per frame for elimination at 65,536 receivers (256 x 256), six frames
b=$1; t=$2; o=/tmp/f65-$$
RAYON_NUM_THREADS=$t $b render --scene benches/scenes/grid-256x256.toml --method certificate-elimination --frames 6 --budget 2 --scale 1 --out $o --force > /dev/null 2>&1
awk -F, 'NR==1{for(i=1;i<=NF;i++)h[$i]=i;next}{printf "%.1f ", $h["batch_us"]/1e3}' $o/timings.csv; echo
rm -rf $o

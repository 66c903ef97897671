#!/bin/bash
# usage: abg.sh method rounds frames scene binA binB ...  -> lines "bin th f0 f1 ..."
method=$1; rounds=$2; frames=$3; scene=$4; shift 4
for r in $(seq $rounds); do for b in "$@"; do for th in 1 2; do
 RAYON_NUM_THREADS=$th /tmp/aureole-$b render --scene benches/scenes/$scene.toml --method $method --frames $frames --budget 2 --scale 1 --out /tmp/fr-$b-$th --force > /dev/null
 echo "$b $th $(awk -F, 'NR>1{printf "%.2f ", $4/1e3}' /tmp/fr-$b-$th/timings.csv)"
done; done; done

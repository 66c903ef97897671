#!/bin/bash
# usage: abf.sh rounds frames scene binA binB ...  -> lines "bin th f0 f1 ..."
rounds=$1; frames=$2; scene=$3; shift 3
for r in $(seq $rounds); do for b in "$@"; do for th in 1 2; do
 RAYON_NUM_THREADS=$th /tmp/aureole-$b render --scene benches/scenes/$scene.toml --method certificate-elimination --frames $frames --budget 2 --scale 1 --out /tmp/fr-$b-$th --force > /dev/null
 echo "$b $th $(awk -F, 'NR>1{printf "%.2f ", $4/1e3}' /tmp/fr-$b-$th/timings.csv)"
done; done; done

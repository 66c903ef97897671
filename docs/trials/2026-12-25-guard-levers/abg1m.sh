#!/bin/bash
# usage: abg1m.sh method rounds frames binA binB ...
method=$1; rounds=$2; frames=$3; shift 3
for r in $(seq $rounds); do for b in "$@"; do for th in 1 2; do
 RAYON_NUM_THREADS=$th /usr/bin/time -f '%M %e' -o /tmp/tmg1m.txt /tmp/aureole-$b render --scene benches/scenes/grid-1024x1024.toml --method $method --frames $frames --budget 2 --scale 1 --out /tmp/g1m-$b-$th --force > /dev/null
 echo "$b $th $(awk -F, 'NR>1{printf "%.1f ", $4/1e3}' /tmp/g1m-$b-$th/timings.csv) # rss_kb,wall $(cat /tmp/tmg1m.txt)"
done; done; done

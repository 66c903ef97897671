#!/bin/bash
rounds=$1; frames=$2; shift 2
for r in $(seq $rounds); do for b in "$@"; do for th in 1 2; do
 RAYON_NUM_THREADS=$th /usr/bin/time -f '%M %e' -o /tmp/tm1m.txt /tmp/aureole-$b render --scene benches/scenes/grid-1024x1024.toml --method certificate-elimination --frames $frames --budget 2 --scale 1 --out /tmp/fr1m-$b-$th --force > /dev/null
 echo "$b $th $(awk -F, 'NR>1{printf "%.1f ", $4/1e3}' /tmp/fr1m-$b-$th/timings.csv) # rss_kb,wall $(cat /tmp/tm1m.txt)"
done; done; done

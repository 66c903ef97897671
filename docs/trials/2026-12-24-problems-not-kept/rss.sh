#!/usr/bin/env bash
# usage: rss.sh OUT ROUNDS bin... : peak RSS and batch times of the render benches/frames.sh
# makes at 1,048,576 receivers (both methods, four frames, two threads)
out=$1; rounds=$2; shift 2
cd /work/main
for r in $(seq 1 $rounds); do
  for bin in "$@"; do
    /usr/bin/time -f '%M %e' -o /tmp/rss.time $bin render --scene benches/scenes/grid-1024x1024.toml \
      --method certificate-elimination,guarded-active --frames 4 --budget 2 --scale 1 --out /tmp/rss-out --force > /dev/null
    read -r kb wall < /tmp/rss.time
    echo "$r $(basename $bin) peak_rss_mib $((kb / 1024)) wall_s $wall $(tail -n +2 /tmp/rss-out/timings.csv | awk -F, '{printf "%s%s:%.0f ", substr($1,1,1), $3, $4/1e3}')"
  done
done > $out

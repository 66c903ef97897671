#!/usr/bin/env bash
# Frames of any size (docs/BENCHMARKS.md): renders floor36 scene 100's lights and spheres over
# 32 x 64 (floor36's grid), 64^2, 256^2 and 1024^2 receivers (benches/scenes/grid-*.toml) with
# certificate elimination and the v2 guard, two frames each (cold, then a warm revisit),
# budget 2, one `aureole render` process per size, and prints per size the batch time of each
# frame (timings.csv), the time per term, the process's peak RSS and wall time (the wall
# includes the prior, the reference, the audit and the images). Usage:
# benches/frames.sh [OUT_DIR] [SIZES...] (sizes are ROWSxCOLS, default
# "32x64 64x64 256x256 1024x1024"; the last takes a minute or more and ~5 GiB). The rows also
# go to OUT_DIR/scaling.csv, and examples/frames_figure.rs draws them as OUT_DIR/scaling.png
# (log-log: batch time against receivers x emitters). FRAMES (default 2) renders more frames;
# the table and scaling.csv keep frames 0 and 1, each size's timings.csv has them all.
set -euo pipefail
out=${1:-target/frames}
shift || true
sizes=${*:-32x64 64x64 256x256 1024x1024}
bin=target/release/aureole
cargo build --release --quiet
mkdir -p "$out"
echo "receivers,terms,method,cold_ms,warm_ms,ns_per_term_cold,peak_rss_mib,wall_s" > "$out/scaling.csv"
printf '| receivers | terms | method | frame 0 (cold) ms | frame 1 (warm) ms | ns / term (cold) | peak RSS MiB | wall s |\n|---|---|---|---|---|---|---|---|\n'
for n in $sizes; do
    dir="$out/grid-$n"
    /usr/bin/time -f '%M %e' -o "$out/grid-$n.time" \
        "$bin" render --scene "benches/scenes/grid-$n.toml" --method certificate-elimination,guarded-active \
        --frames "${FRAMES:-2}" --budget 2 --scale 1 --out "$dir" --force > "$out/grid-$n.txt"
    read -r rss_kb wall < "$out/grid-$n.time"
    receivers=$((${n%x*} * ${n#*x}))
    terms=$((receivers * 36))
    awk -F, -v r="$receivers" -v t="$terms" -v rss="$rss_kb" -v wall="$wall" -v csv="$out/scaling.csv" '
        NR > 1 { us[$1, $3] = $4; if (!($1 in seen)) { seen[$1] = 1; order[++k] = $1 } }
        END {
            for (i = 1; i <= k; i++) {
                m = order[i]
                printf "| %d | %d | %s | %.2f | %.2f | %.0f | %.0f | %s |\n", r, t, m, us[m, 0] / 1e3, us[m, 1] / 1e3, us[m, 0] * 1e3 / t, rss / 1024, wall
                printf "%d,%d,%s,%.3f,%.3f,%.1f,%.0f,%s\n", r, t, m, us[m, 0] / 1e3, us[m, 1] / 1e3, us[m, 0] * 1e3 / t, rss / 1024, wall >> csv
            }
        }' "$dir/timings.csv"
done
cargo run --release --quiet --example frames_figure -- "$out/scaling.csv" "$out/scaling.png"

#!/usr/bin/env bash
# Memory per stored fact (docs/BENCHMARKS.md, issue 15 item 5): renders floor36 scene 100's
# lights and spheres over a grid (benches/scenes/grid-ROWSxCOLS.toml, default 32x64) for FRAMES
# frames at budget 2 with every memory kind, and prints, for the first and the last frame, each
# method's stored terms and the heap bytes of its memories per stored term (frames.csv's
# `stored_facts`/`fact_bytes`, `world_records`/`world_bytes`, `screen_terms`/`screen_bytes`:
# `FactStore::heap_bytes`, `WorldMemory::heap_bytes`, `ScreenHistory::heap_bytes`).
# Usage: benches/memory.sh [OUT_DIR] [GRID] [FRAMES] (defaults target/memory 32x64 40).
set -euo pipefail
out=${1:-target/memory}
grid=${2:-32x64}
frames=${3:-40}
bin=target/release/aureole
cargo build --release --quiet
"$bin" render --scene "benches/scenes/grid-$grid.toml" \
    --method certificate-elimination,certificate-elimination-per-sphere,certificate-elimination-snapshot,guarded-active,screen-cv \
    --frames "$frames" --budget 2 --scale 1 --out "$out" --force > "$out.txt"
last=$((frames - 1))
printf '| method | frame | stored facts | B / fact | world records | B / record | screen terms | B / term |\n|---|---|---|---|---|---|---|---|\n'
awk -F, -v last="$last" '
    function per(b, n) { return n > 0 ? sprintf("%.1f", b / n) : "-" }
    NR == 1 { for (i = 1; i <= NF; i++) h[$i] = i; next }
    $h["frame"] == 0 || $h["frame"] == last {
        printf "| %s | %s | %s | %s | %s | %s | %s | %s |\n", $h["method"], $h["frame"],
            $h["stored_facts"], per($h["fact_bytes"], $h["stored_facts"]),
            $h["world_records"], per($h["world_bytes"], $h["world_records"]),
            $h["screen_terms"], per($h["screen_bytes"], $h["screen_terms"])
    }' "$out/frames.csv"

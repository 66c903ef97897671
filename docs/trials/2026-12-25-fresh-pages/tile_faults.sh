#!/usr/bin/env bash
# Page faults inside the certified tiles (the timed batch) of a 256 x 256 render on one thread,
# for renders of 1 to 4 frames: the difference between consecutive lines is one frame's.
# Usage (repo root, built tree): bash docs/trials/2026-12-25-fresh-pages/tile_faults.sh [BIN]
set -euo pipefail
bin=${1:-target/release/aureole}
for f in 1 2 3 4; do
    RAYON_NUM_THREADS=1 perf record -q -e page-faults -c 1 --call-graph dwarf,8192 -o /tmp/tile-faults.data \
        "$bin" render --scene benches/scenes/grid-256x256.toml --method certificate-elimination \
        --frames "$f" --budget 2 --scale 1 --out /tmp/tile-faults --force > /dev/null 2>&1
    tile=$(perf script -i /tmp/tile-faults.data -F ip,sym 2>/dev/null | awk 'BEGIN{RS=""} /tile_avx2|CertifiedTile/{c++} END{print c+0}')
    total=$(perf script -i /tmp/tile-faults.data -F ip 2>/dev/null | awk 'BEGIN{RS=""} {c++} END{print c+0}')
    echo "frames=$f faults_in_tiles=$tile faults_in_process=$total"
done

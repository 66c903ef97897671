#!/usr/bin/env bash
# The matched-time front at 65,536 receivers (docs/BENCHMARKS.md, issue 15 item 5): renders
# benches/scenes/grid-256x256-motion.toml (floor36 scene 100's lights and spheres over a
# 256 x 256 grid, the spheres moving 0.015 a frame for 16 frames) with E10's methods at
# budgets 1, 2, 4 and 8, then examples/pareto_figure.rs writes pareto.csv, pareto.png and a
# table of each method's mean expected MSE and median batch time over frames 1-15.
# Usage: benches/pareto.sh [OUT_DIR] (default target/pareto; ~5 minutes on 2 cores).
set -euo pipefail
out=${1:-target/pareto}
cargo build --release --quiet
target/release/aureole render --scene benches/scenes/grid-256x256-motion.toml \
    --method raw-importance,guarded-active,global-reset,certificate-iid,certificate-elimination,constant-prior-certificates,unsafe-elimination,certificate-elimination-per-sphere,certificate-elimination-snapshot,certificate-elimination-cf \
    --budget 1,2,4,8 --scale 1 --out "$out" --force > "$out.txt"
cargo run --release --quiet --example pareto_figure -- "$out"

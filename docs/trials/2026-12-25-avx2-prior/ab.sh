#!/usr/bin/env bash
# A/B of prior-evaluation benches: `ab.sh OUT ROUNDS BIN...` runs each criterion binary of
# `benches/prior.rs` in turn, ROUNDS times, pinned to core 1, over the kernels' rows, and
# appends "round bin bench rows_per_s" lines (criterion's median throughput) to OUT.
set -euo pipefail
cd "$(dirname "$0")/../../.."  # the bench reads checkpoints/prior.safetensors from the repo root
out=$1; rounds=$2; shift 2
for r in $(seq 1 "$rounds"); do
  for bin in "$@"; do
    taskset -c 1 "$bin" --bench 'prior_73728_terms/infer_(avx2|avx512)$' \
        --warm-up-time 1 --measurement-time 3 --noplot 2>/dev/null |
      awk -v r="$r" -v b="$(basename "$bin")" '
        /^prior_73728_terms\// { name = $1 }
        /thrpt:/ && /elem\/s/ && name != "" {
          v = $4; u = $5; if (u ~ /^Gelem/) v *= 1e9; else if (u ~ /^Melem/) v *= 1e6; else if (u ~ /^Kelem/) v *= 1e3;
          printf "%s %s %s %.0f\n", r, b, name, v; name = "" }' >> "$out"
  done
done

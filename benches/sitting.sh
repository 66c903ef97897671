#!/usr/bin/env bash
# Every speed measurement of issue 15 in one sitting (docs/BENCHMARKS.md, "Issue 15 in one
# sitting"), one after another on an otherwise idle machine, each step's raw output kept in
# OUT_DIR, then OUT_DIR/summary.md: each goal of the issue beside what this sitting measured
# (examples/sitting_summary.rs reads the files below).
#
#   ROUNDS rounds (default 3) of, each pinned to core 1:
#     oracle-R.txt  the batch oracle and the one-segment oracle on floor36 (item 3)
#     prior-R.txt   prior inference, infer's kernels and burn (item 4)
#     anchor-R.txt  the NumPy anchor's E10-shaped batch (item 1; needs PYTHON and ANCHORS)
#     batch-R.txt   every E10 method's 320-receiver batch at budgets 1, 2, 4, 8, interleaved,
#                   right after the anchor (items 1 and 2)
#   PAIRS alternated pairs (default 5) of benches/frames.sh on one and on two threads, FRAMES
#   frames each (default 4: the cold frame, the first warm one, where every fact block grows
#   to the scene's emitters, and warm frames after it):
#     frames-T-P/   time per frame and per term, peak RSS (item 5); speedup.csv: every pair's
#                   one-thread over two-thread batch time per size, method and frame
#     control.csv   after each pair, examples/two_core_control.rs: the machine's own two-core
#                   speedup on in-register arithmetic in the same minutes (item 5's ceiling)
#     interleaved.csv after each pair, examples/frame_speedup.rs on each grid, one process per
#                   grid and pair: every frame on one thread and on two in the same process,
#                   seconds apart, each with the machine's own speedup of the same second
#                   (docs/trials/2026-12-25-frame-speedup/)
#   memory.txt    benches/memory.sh: bytes per stored fact, every memory kind (item 5)
#   pareto/       benches/pareto.sh: the matched-time front at 65,536 receivers (item 5)
#   shadow.txt    ours, Embree and Mitsuba 3 on the same 73,728 segments (item 6; needs PYTHON)
#
# Usage: benches/sitting.sh [OUT_DIR] (default target/sitting). PYTHON (a venv's python with
# numpy, embreex and mitsuba) and ANCHORS (a copy of ../shared/anchors) come from the
# environment; without them the steps that need them are skipped and say so. SIZES (default
# "32x64 64x64 256x256 1024x1024") are frames.sh's grids. ~25 minutes on a 2-vCPU VM with
# two frames a render, 26-35 minutes with the default four (2026-12-21), and ~3 more for the
# interleaved frames (2026-12-25); needs ~6 GiB of memory.
# Leave the tree alone while it runs: a step that finds a source changed or added stops it.
set -euo pipefail
out=${1:-target/sitting}
sizes=${SIZES:-32x64 64x64 256x256 1024x1024}
rounds=${ROUNDS:-3}
pairs=${PAIRS:-5}
mkdir -p "$out"
: > "$out/steps.txt"
# What every step measures: `cargo bench` and frames.sh rebuild before they run, so a tracked
# file edited during the sitting would silently change the build its later steps time (it
# happened: docs/trials/2026-12-25-plan-chunks/). Each step first checks that the files a
# build reads (all but docs/ and Markdown) hold what they held when the sitting began, and
# stops the sitting if not.
# Untracked files count too (a new source file is built as soon as a module names it), except
# ignored ones (target/) and this sitting's own outputs where they lie inside the tree.
# (Outside a git checkout nothing is listed, and the check never fires.)
rel_out=$(realpath -m --relative-to=. "$out")
case $rel_out in
    .. | ../* | /*) own_outputs=() ;;
    *) own_outputs=(":!$rel_out") ;;
esac
tree_state() {
    (git ls-files -z --cached --others --exclude-standard -- . ':!docs' ':!*.md' ${own_outputs[@]+"${own_outputs[@]}"} 2> /dev/null || true) |
        xargs -0 -r sha256sum | sha256sum
}
tree=$(tree_state)
stamp() {
    if [[ "$(tree_state)" != "$tree" ]]; then
        echo "sitting stopped before \"$1\": files a build reads changed since it began, so this step would rebuild and measure another build; revert the edits or start a new sitting" | tee -a "$out/steps.txt" >&2
        exit 1
    fi
    echo "== $1: $(date -u +%FT%TZ)" | tee -a "$out/steps.txt"
}
{ lscpu | grep -E 'Model name|^CPU\(s\)|^CPU family|^Model:'; grep -o -w -E 'avx2|avx512f|fma' /proc/cpuinfo | sort -u | tr '\n' ' '; echo; rustc --version; git rev-parse HEAD; } > "$out/machine.txt" 2>&1 || true
cargo build --release --quiet
cargo build --release --quiet --example sitting_summary --example frames_figure --example pareto_figure \
    --example two_core_control --example frame_speedup
cargo bench --no-run --quiet --bench batch --bench prior 2> /dev/null
cargo bench --no-run --quiet -p datagen --bench clearance 2> /dev/null

for r in $(seq 1 "$rounds"); do
    stamp "oracle $r"
    taskset -c 1 cargo bench --quiet -p datagen --bench clearance -- oracle/ > "$out/oracle-$r.txt" 2>&1
    stamp "prior $r"
    taskset -c 1 cargo bench --quiet --bench prior > "$out/prior-$r.txt" 2>&1
    if [[ -n "${PYTHON:-}" && -n "${ANCHORS:-}" ]]; then
        stamp "anchor $r"
        (cd "$ANCHORS" && ANCHOR_NO_WAIT=1 OPENBLAS_NUM_THREADS=1 taskset -c 1 "$PYTHON" w1_batch.py --skip-verify) > "$out/anchor-$r.txt" 2>&1
    else
        echo "anchor skipped: set PYTHON and ANCHORS" | tee "$out/anchor-$r.txt"
    fi
    stamp "batch $r"
    taskset -c 1 cargo bench --quiet --bench batch -- e10/ --warm-up-time 0.5 --measurement-time 1 > "$out/batch-$r.txt" 2>&1
done

echo "pair,receivers,method,frame,one_thread_ms,two_threads_ms,speedup" > "$out/speedup.csv"
echo "pair,kind,round,one_thread_ms,two_threads_ms,speedup" > "$out/control.csv"
echo "pair,receivers,method,frame,one_thread_ms,two_threads_ms,speedup,control_speedup" > "$out/interleaved.csv"
for p in $(seq 1 "$pairs"); do
    for t in 1 2; do
        stamp "frames, pair $p, $t thread(s)"
        FRAMES=${FRAMES:-4} RAYON_NUM_THREADS=$t benches/frames.sh "$out/frames-$t-$p" $sizes > "$out/frames-$t-$p.md"
    done
    for n in $sizes; do
        paste -d, "$out/frames-1-$p/grid-$n/timings.csv" "$out/frames-2-$p/grid-$n/timings.csv" |
            awk -F, -v p="$p" -v r=$((${n%x*} * ${n#*x})) '
            NR == 1 { for (i = 1; i <= NF / 2; i++) h[$i] = i; next }
            { w = NF / 2; a = $h["batch_us"]; b = $(h["batch_us"] + w)
              printf "%d,%d,%s,%s,%.3f,%.3f,%.3f\n", p, r, $h["method"], $h["frame"], a / 1e3, b / 1e3, a / b }' >> "$out/speedup.csv"
    done
    stamp "control, pair $p"
    target/release/examples/two_core_control 2 | sed "s/^/$p,/" >> "$out/control.csv"
    stamp "interleaved frames, pair $p"
    for n in $sizes; do
        target/release/examples/frame_speedup "benches/scenes/grid-$n.toml" "${FRAMES:-4}" 2>> "$out/interleaved.log" |
            sed "s/^/$p,/" >> "$out/interleaved.csv"
    done
done
stamp memory
benches/memory.sh "$out/memory" > "$out/memory.txt"
stamp pareto
benches/pareto.sh "$out/pareto" > "$out/pareto.txt"
if [[ -n "${PYTHON:-}" ]]; then
    stamp shadow
    target/release/aureole scene --id 100 --export "$out/s100.toml" --terms "$out/s100-terms.csv" --force > /dev/null
    taskset -c 1 "$PYTHON" examples/side-by-side/shadow_rays.py "$out/s100.toml" "$out/s100-terms.csv" > "$out/shadow.txt" 2>&1
else
    echo "shadow rays skipped: set PYTHON" | tee "$out/shadow.txt"
fi
stamp end
target/release/examples/sitting_summary "$out" | tee "$out/summary.md"

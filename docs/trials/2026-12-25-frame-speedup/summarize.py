"""Per (method, frame) of one CSV of this trial: rounds, median one- and two-thread batch ms,
the median speedup and its range, the median control speedup and the render's own batch ms
(where the file has them). Usage: python3 summarize.py FILE.csv"""
import csv
import statistics as st
import sys

rows = list(csv.DictReader(open(sys.argv[1])))
by = {}
for r in rows:
    by.setdefault((r["method"], int(r["frame"])), []).append(r)
print("| method | frame | rounds | 1 thread ms | 2 threads ms | speedup | range | control | render ms |")
print("|---|---|---|---|---|---|---|---|---|")
for (method, frame), v in sorted(by.items()):
    col = lambda k: [float(r[k]) for r in v]
    sp = col("speedup")
    control = f"{st.median(col('control_speedup')):.2f}x" if "control_speedup" in v[0] else "-"
    own = f"{float(v[0]['render_ms']):.1f}" if "render_ms" in v[0] else "-"
    print(
        f"| {method} | {frame} | {len(v)} | {st.median(col('one_thread_ms')):.1f} | "
        f"{st.median(col('two_threads_ms')):.1f} | {st.median(sp):.2f}x | {min(sp):.2f}-{max(sp):.2f} | {control} | {own} |"
    )

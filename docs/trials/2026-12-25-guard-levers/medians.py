"""Per build and thread count, each frame's median time (ms) over the runs of an A/B file.
Usage: python3 medians.py FILE  (lines "build threads f0 f1 ...", as abg.sh writes them)."""
import statistics as st
import sys

rows = {}
for line in open(sys.argv[1]):
    p = line.split("#")[0].split()
    if len(p) < 3:
        continue
    rows.setdefault((p[0], p[1]), []).append([float(x) for x in p[2:]])
for (build, threads), runs in rows.items():
    frames = min(len(r) for r in runs)
    print(build, f"{threads} thread(s)", " ".join(f"{st.median(r[f] for r in runs):.2f}" for f in range(frames)))

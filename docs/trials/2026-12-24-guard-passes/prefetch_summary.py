# Medians of warm frames 2-5 (after the blocks grew) per build and thread count, over the runs
# of frames65k.sh in the given files (lines "NAME tT: ms ms ms ms ms ms").
import re, statistics as st, sys, collections
runs = collections.defaultdict(list)
for f in sys.argv[1:]:
    for line in open(f):
        m = re.match(r'(\S+) (t\d): (.*)', line)
        if m:
            ms = [float(x) for x in m[3].split()]
            runs[(m[1], m[2])].append(st.median(ms[2:6]))
for (b, t), v in sorted(runs.items(), key=lambda kv: (kv[0][1], kv[0][0])):
    print(f"{b:8s} {t}: median of warm frames 2-5 per run {[round(x, 1) for x in v]}, median {st.median(v):.1f} ms")

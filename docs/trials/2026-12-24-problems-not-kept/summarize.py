"""Medians per build, thread count, method and frame of run.sh / run2.sh / rss.sh outputs.
Usage: python3 summarize.py FILE..."""
import statistics, sys
for path in sys.argv[1:]:
    cells = {}
    for line in open(path):
        f = line.split()
        if len(f) < 4:
            continue
        build = f[1]
        if f[2] == "peak_rss_mib":
            cells.setdefault((build, "rss"), {}).setdefault("MiB", []).append(float(f[3]))
            rest, threads = f[6:], "2"
        else:
            rest, threads = f[3:], f[2]
        for k, v in enumerate(rest):
            # "c1:40.5" (method initial and frame) or a bare time (elimination's frame k)
            key, value = v.split(":") if ":" in v else (f"c{k}", v)
            cells.setdefault((build, threads), {}).setdefault(key, []).append(float(value))
    print(f"## {path}")
    for (build, threads), frames in cells.items():
        parts = [f"{k} {statistics.median(v):.1f} ({min(v):.1f}-{max(v):.1f})" for k, v in frames.items()]
        print(f"{build:18s} {threads:>3s}: " + "; ".join(parts))

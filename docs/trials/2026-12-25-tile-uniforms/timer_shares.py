"""The uniforms pass's time per frame and its share of the batch, from uniform-timer.txt.
Usage: python3 timer_shares.py uniform-timer.txt"""
import re
import statistics as st
import sys

rows, threads = {}, None
for line in open(sys.argv[1]):
    m = re.match(r"round \d+ threads (\d)", line)
    if m:
        threads = m.group(1)
        continue
    m = re.match(r"frame (\d) uniforms_ms ([\d.]+) batch_ms ([\d.]+)", line)
    if m:
        rows.setdefault((threads, m.group(1)), []).append((float(m.group(2)), float(m.group(3))))
print("| threads | frame | uniforms ms, median (range) | share of the batch (median) |")
print("|---|---|---|---|")
for (threads, frame), v in sorted(rows.items()):
    u = [a for a, _ in v]
    print(f"| {threads} | {frame} | {st.median(u):.2f} ({min(u):.2f}-{max(u):.2f}) | {st.median(a / b for a, b in v):.3f} |")

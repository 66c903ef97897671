"""Per render and frame of tile-times.txt: the frame's tile pass (ms), its tiles' median
duration (ms) and the busy time of each rayon thread. Usage: python3 tile_times.py tile-times.txt"""
import re
import statistics as st
import sys

print("| round | threads | frame | tile pass ms | median tile ms | busy ms, thread 0 / 1 |")
print("|---|---|---|---|---|---|")
rnd = threads = None
frame = 0
for line in open(sys.argv[1]):
    m = re.match(r"round (\d+) threads (\d)", line)
    if m:
        rnd, threads, frame = m.group(1), m.group(2), 0
        continue
    m = re.match(r"tiles \d+ end ([\d.]+) busy ([\d.]+) ([\d.]+) last [\d.]+ [\d.]+ durs (.*)", line)
    if m:
        durs = [float(x) for x in m.group(4).split()]
        print(f"| {rnd} | {threads} | {frame} | {float(m.group(1)):.1f} | {st.median(durs):.2f} | {m.group(2)} / {m.group(3)} |")
        frame += 1

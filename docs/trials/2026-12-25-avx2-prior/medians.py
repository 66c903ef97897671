"""Median rows/s per binary and bench, and each round's ratio to the first binary:
`python3 medians.py ab.txt`."""
import collections, statistics, sys

rows = [l.split() for l in open(sys.argv[1]) if l.strip()]
by = collections.defaultdict(list)
per_round = collections.defaultdict(dict)
for r, b, name, v in rows:
    # A binary's k-th run of a bench pairs with the others' k-th (the file may join several
    # runs of ab.sh, whose round numbers restart).
    per_round[(name, len(by[(name, b)]))][b] = float(v)
    by[(name, b)].append(float(v))
bins = list(dict.fromkeys(b for _, b, _, _ in rows))
for name in sorted({n for n, _ in by}):
    print(name)
    for b in bins:
        vs = by[(name, b)]
        ratios = [d[b] / d[bins[0]] for (n, _), d in per_round.items() if n == name and b in d and bins[0] in d]
        print(f"  {b:12s} median {statistics.median(vs)/1e6:6.2f} M/s  (range {min(vs)/1e6:.2f}-{max(vs)/1e6:.2f}, n={len(vs)})"
              f"  per-round ratio to {bins[0]}: median {statistics.median(ratios):.3f} ({min(ratios):.3f}-{max(ratios):.3f})")

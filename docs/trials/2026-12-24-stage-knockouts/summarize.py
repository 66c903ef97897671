"""Per round of knockouts-with-anchor.txt: NumPy cert-const and each knockout's elimination and
guard medians (us), and elimination over the NumPy anchor of the same round.
usage: python3 summarize.py knockouts-with-anchor.txt"""
import re, sys
rounds, cur = [], None
for line in open(sys.argv[1]):
    if line.startswith("== anchor"):
        rounds.append({}); cur = "anchor"; continue
    if line.startswith("=="):
        cur = line.split()[1]; continue
    m = re.match(r"cert-const median\s+([\d.]+)", line)
    if m: rounds[-1]["numpy"] = float(m[1])
    m = re.match(r"\s+e10/(certificate_elimination|guarded_active)/n2\s+median\s+([\d.]+)", line)
    if m: rounds[-1][(cur, m[1])] = float(m[2])
names = {"K0": "as shipped", "K1": "no estimator arithmetic", "K2": "no queries, no commits", "K3": "neither"}
print("| knockout | " + " | ".join(f"round {i + 1}: elimination us (/ NumPy), guard us" for i in range(len(rounds))) + " |")
print("|---|" + "---|" * len(rounds))
for k, name in names.items():
    cells = [f"{r[(k, 'certificate_elimination')]:.1f} ({r[(k, 'certificate_elimination')] / r['numpy']:.3f}), {r[(k, 'guarded_active')]:.1f}" for r in rounds]
    print(f"| {k}: {name} | " + " | ".join(cells) + " |")
print("| NumPy cert-const | " + " | ".join(f"{r['numpy']:.1f}" for r in rounds) + " |")

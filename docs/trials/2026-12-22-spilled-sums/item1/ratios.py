"""Item 1 from this folder's raw outputs: per round, NumPy cert-const's median and each
build's E10 n = 1, 2, 4 medians (interleaved pass), and their ratios to cert-const."""
import re, sys, os, statistics as st
d = os.path.dirname(os.path.abspath(__file__))
def after(l, k):
    m = re.search(k + r'\s+([\d.]+)', l); return float(m[1]) if m else None
meths = ['certificate_elimination', 'guarded_active', 'certificate_iid', 'constant_prior_certificates', 'raw_importance', 'global_reset', 'unsafe_elimination']
rows = {}
for r in (1, 2, 3):
    a = [l for l in open(f'{d}/anchor-{r}.txt') if l.startswith('cert-const')]
    numpy = after(a[0], 'median')
    for b in ('base', 'new'):
        med = {}
        for l in open(f'{d}/batch-{b}-{r}.txt'):
            m = re.match(r'\s+e10/(\S+)/n(\d)\s+median\s+([\d.]+)', l)
            if m: med[(m[1], m[2])] = float(m[3])
        rows[(r, b)] = (numpy, med)
print('round build cert-const_us ' + ' '.join(f'{m}/n{n}' for n in '124' for m in meths[:2]))
for (r, b), (numpy, med) in sorted(rows.items()):
    print(r, b, numpy, ' '.join('%.1f (%.3f)' % (med[(m, n)], med[(m, n)] / numpy) for n in '124' for m in meths[:2]))
print()
for b in ('base', 'new'):
    for n in '124':
        for m in meths:
            v = [rows[(r, b)][1][(m, n)] / rows[(r, b)][0] for r in (1, 2, 3)]
            print(f'{b} n{n} {m:<28} per cert-const ' + ' '.join('%.3f' % x for x in v) + '  median %.3f' % st.median(v))
    print()

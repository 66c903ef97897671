import sys, statistics as st
rows={}
for line in open(sys.argv[1]):
    p=line.split("#")[0].split()
    if len(p)<3 or p[1] not in ('1','2'): continue
    rows.setdefault(p[0],{}).setdefault(p[1],[]).append([float(x) for x in p[2:]])
for b,d in rows.items():
    one,two=d['1'],d['2']
    nf=min(len(one[0]),len(two[0]))
    mins=[min(r[f] for r in one)/min(r[f] for r in two) for f in range(nf)]
    pairs=[st.median([o[f]/t[f] for o,t in zip(one,two)]) for f in range(nf)]
    print(b, 'min-ratio', ' '.join(f'{x:.2f}' for x in mins), '| median pair', ' '.join(f'{x:.2f}' for x in pairs))

import re,sys,collections,statistics as st
d=collections.defaultdict(lambda: collections.defaultdict(list)); cur=None
for l in open(sys.argv[1]):
    if l.startswith('=='): cur=l.split()[1]; continue
    m=re.match(r'\s+e10/(\S+)/n2\s+median\s+([\d.]+)',l)
    if m: d[cur][m[1]].append(float(m[2]))
names=list(next(iter(d.values())).keys())
print('%-8s'%'us'+''.join('%10s'%n.replace('certificate_elimination','elim').replace('certificate','cert')[:9] for n in names))
for b in d:
    print('%-8s'%b+''.join('%10.1f'%st.median(d[b][n]) for n in names))

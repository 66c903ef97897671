import re,sys,collections,statistics as st
runs=collections.defaultdict(list); cur=None
for l in open(sys.argv[1]):
    if l.startswith('=='): cur=l.split()[1]; r={}; runs[cur].append(r); continue
    m=re.match(r'\s+e10/(\S+)/n2\s+median\s+([\d.]+)',l)
    if m: r[m[1]]=float(m[2])
for b,rs in runs.items():
    for m in ['certificate_elimination','certificate_iid','certificate_elimination_snapshot','certificate_elimination_cf','guarded_active']:
        print(b, m, ' '.join('%.3f'%(r[m]/r['raw_importance']) for r in rs), 'med %.3f'%st.median(r[m]/r['raw_importance'] for r in rs))

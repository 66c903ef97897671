import sys,re,collections,statistics as st
cur=None; d=collections.defaultdict(list)
for f in sys.argv[1:]:
  for l in open(f):
    if l.startswith('=='): cur=l.split()[1]; run={}; d[cur].append(run); continue
    m=re.match(r'\s+e10/(\S+)/n(\d)\s+median\s+([\d.]+)',l)
    if m: run[m[1]]=float(m[3])
g='guarded_active'
for b,runs in d.items():
    rs=[r for r in runs if g in r]
    for m in ['certificate_elimination','certificate_iid','constant_prior_certificates','global_reset','raw_importance']:
        xs=[r[m]/r[g] for r in rs]
        print('%-8s %-28s /guard med %.3f  runs %s'%(b,m,st.median(xs),' '.join('%.3f'%x for x in xs)))

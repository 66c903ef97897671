#!/bin/bash
# (trial helper, as run: binaries /tmp/batch-NAME built from the commits the README names)
# usage: ab3.sh OUT reps binA binB ...   (n2 only; alternated; per-ref ratios)
out=$1; reps=$2; shift 2
: > $out
for r in $(seq $reps); do for b in "$@"; do
  echo "== $b" >> $out
  BATCH_ROUNDS=800 taskset -c 1 /tmp/batch-$b --bench /n2 --warm-up-time 0.3 --measurement-time 0.3 2>&1 | grep -E "^  (e10/.*n2|reference)" >> $out
done; done
python3 - $out <<'PY'
import sys,re,collections,statistics as st
cur=None; d=collections.defaultdict(list)
for l in open(sys.argv[1]):
    if l.startswith('=='): cur=l.split()[1]; run={}; d[cur].append(run); continue
    m=re.match(r'\s+e10/(\S+)/n(\d)\s+median\s+([\d.]+).*per ref ([\d.]+)',l)
    if m: run[m[1]]=(float(m[3]),float(m[4]))
    m=re.match(r'\s+reference.*median\s+([\d.]+)',l)
    if m: run['ref']=(float(m[1]),1.0)
meths=['raw_importance','guarded_active','global_reset','certificate_iid','certificate_elimination','constant_prior_certificates','unsafe_elimination']
print('%-12s'%'per ref'+''.join('%14s'%m[:13] for m in meths)+'   ref us')
for b,runs in d.items():
    for r in runs:
        print('%-12s'%b+''.join('%14.3f'%r[m][1] for m in meths)+'   %.1f'%r['ref'][0])
for b,runs in d.items():
    print('%-12s'%(b+' med')+''.join('%14.3f'%st.median(r[m][1] for r in runs) for m in meths))
PY

#!/bin/bash
# (trial helper, as run: binaries /tmp/batch-NAME built from the commits the README names)
# usage: ab.sh OUT binA binB reps
out=$1; A=$2; B=$3; reps=${4:-4}
: > $out
for r in $(seq $reps); do for b in $A $B; do
  echo "== $b" >> $out
  BATCH_ROUNDS=600 taskset -c 1 /tmp/batch-$b --bench e10/ --warm-up-time 0.5 --measurement-time 0.5 2>&1 | grep -E "^  e10/.*(n1|n2|n4)" | grep -E "raw_imp|guarded|certificate_iid|certificate_elimination/|constant_prior" >> $out
done; done
python3 - $out <<'PY'
import sys,re,collections
cur=None; d=collections.defaultdict(list)
for l in open(sys.argv[1]):
    if l.startswith('=='): cur=l.split()[1]; run={} ; d[cur].append(run); continue
    m=re.match(r'\s+e10/(\S+)/n(\d)\s+median\s+([\d.]+)',l)
    if m: run[(m[1],m[2])]=float(m[3])
for b,runs in d.items():
    for n in '124':
        er=[r[('certificate_elimination',n)]/r[('raw_importance',n)] for r in runs]
        eg=[r[('certificate_elimination',n)]/r[('guarded_active',n)] for r in runs]
        e=[r[('certificate_elimination',n)] for r in runs]
        print(b,'n'+n,'elim us',' '.join('%.0f'%x for x in e),' elim/raw',' '.join('%.3f'%x for x in er),' elim/guard',' '.join('%.3f'%x for x in eg))
PY

# Stages of the timed batch in `perf script -F ip,sym` output: stacks inside BatchBench::batch
# but not criterion's iter_batched pass (the interleaved pass), leaf then inclusive shares.
# usage: python3 batch_stages.py perf-script.txt
import re,collections,sys
stacks=[];cur=[]
for line in open(sys.argv[1]):
    line=line.rstrip()
    if not line:
        if cur: stacks.append(cur); cur=[]
        continue
    parts=line.split(None,1)
    cur.append(parts[1] if len(parts)>1 else '?')
if cur: stacks.append(cur)
inb=[s for s in stacks if any('BatchBench::batch' in f for f in s) and not any('iter_batched' in f for f in s)]
print(len(stacks),len(inb))
leaf=collections.Counter()
for s in inb: leaf[s[0][:90]]+=1
for k,v in leaf.most_common(25): print(f"{100*v/len(inb):5.1f}% {k}")
inc=collections.Counter()
for s in inb:
    seen=set()
    for f in s:
        f=re.sub(r'<.*','',f)[:70]
        if f not in seen: seen.add(f); inc[f]+=1
print('--- inclusive')
for k,v in inc.most_common(90)[20:]: print(f"{100*v/len(inb):5.1f}% {k}")

import csv,sys,statistics as st,collections
d=collections.defaultdict(list)
for f in sys.argv[1:]:
    for r in csv.DictReader(open(f)):
        d[(r['method'],int(r['frame']))].append((float(r['one_thread_us']),float(r['two_threads_us'])))
for k,v in sorted(d.items()):
    sp=[a/b for a,b in v]
    print(k, 'one %.2f ms two %.2f ms speedup med %.2f range %.2f-%.2f'%(st.median(a for a,_ in v)/1e3, st.median(b for _,b in v)/1e3, st.median(sp), min(sp), max(sp)))

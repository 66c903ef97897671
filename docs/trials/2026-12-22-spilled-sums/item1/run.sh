#!/bin/bash
# Item 1 in one sitting: the NumPy anchor, then this build's and the base build's interleaved
# batch pass (n1, n2, n4, n8), three rounds, one core.
out=/tmp/item1
for r in 1 2 3; do
  (cd /tmp/anchors && ANCHOR_NO_WAIT=1 OPENBLAS_NUM_THREADS=1 taskset -c 1 /tmp/venv/bin/python w1_batch.py --skip-verify) > $out/anchor-$r.txt 2>&1
  (cd /work/main && taskset -c 1 /tmp/batch-new --bench e10/ --warm-up-time 0.5 --measurement-time 1) > $out/batch-new-$r.txt 2>&1
  (cd /work/main && taskset -c 1 /tmp/batch-r0 --bench e10/ --warm-up-time 0.5 --measurement-time 1) > $out/batch-base-$r.txt 2>&1
done
echo finished > $out/done

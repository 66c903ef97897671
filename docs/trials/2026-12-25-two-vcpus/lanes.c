// The VM's two-vCPU speedup on in-register floating-point work (no memory traffic), by how much
// of a core's vector units the work uses: CHAINS independent AVX2 fused multiply-add chains per
// thread (1: latency-bound, like spin.c; 8: enough to keep both FMA pipes of a Zen core busy).
// A fixed total of work on one thread, then split over two, alternated per round.
// Usage: lanes CHAINS MILLIONS ROUNDS   (build: gcc -O2 -pthread lanes.c -o lanes)
#include <immintrin.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static long per;
static int chains;
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + t.tv_nsec * 1e-9; }
__attribute__((target("avx2,fma"))) static void *run(void *out) {
    __m256d a[8];
    for (int i = 0; i < 8; i++) a[i] = _mm256_set1_pd(1.0 + i * 1e-3);
    const __m256d m = _mm256_set1_pd(0.9999999), c = _mm256_set1_pd(1e-9);
    if (chains == 1) {
        for (long it = 0; it < per; it++) a[0] = _mm256_fmadd_pd(a[0], m, c);
    } else {
        for (long it = 0; it < per / 8; it++)
            for (int i = 0; i < 8; i++) a[i] = _mm256_fmadd_pd(a[i], m, c);
    }
    double s = 0, t[4];
    for (int i = 0; i < 8; i++) { _mm256_storeu_pd(t, a[i]); s += t[0]; }
    *(double *)out = s;
    return 0;
}
int main(int argc, char **argv) {
    chains = atoi(argv[1]);
    long total = atol(argv[2]) * 1000000L;
    int rounds = atoi(argv[3]);
    double sink[2];
    for (int r = 0; r < rounds; r++) {
        double t[3];
        for (int th = 1; th <= 2; th++) {
            per = total / th;
            pthread_t h[2];
            double t0 = now();
            for (int k = 0; k < th; k++) pthread_create(&h[k], 0, run, &sink[k]);
            for (int k = 0; k < th; k++) pthread_join(h[k], 0);
            t[th] = now() - t0;
        }
        printf("chains %d round %d: one thread %.1f ms, two threads %.1f ms, speedup %.2fx\n", chains, r + 1, t[1] * 1e3, t[2] * 1e3, t[1] / t[2]);
    }
    return sink[0] < 0;
}

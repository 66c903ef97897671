#include <stdio.h>
#include <stdlib.h>
#include <omp.h>
#include <stdint.h>
// Dependent random loads (pointer chase) over N slots of 64 B, one chain per thread.
int main(int argc, char **argv) {
    size_t n = (size_t)atol(argv[1]); long steps = atol(argv[2]);
    size_t *next = malloc(n * 8 * sizeof(size_t));
    size_t *perm = malloc(n * sizeof(size_t));
    for (size_t i = 0; i < n; i++) perm[i] = i;
    uint64_t s = 88172645463325252ull;
    for (size_t i = n - 1; i > 0; i--) { s ^= s << 13; s ^= s >> 7; s ^= s << 17; size_t j = s % (i + 1); size_t t = perm[i]; perm[i] = perm[j]; perm[j] = t; }
    for (size_t i = 0; i < n; i++) next[perm[i] * 8] = perm[(i + 1) % n] * 8;
    double t = omp_get_wtime();
    size_t sink = 0;
    #pragma omp parallel reduction(+:sink)
    {
        size_t p = perm[omp_get_thread_num() * (n / 2)] * 8;
        for (long k = 0; k < steps; k++) p = next[p];
        sink += p;
    }
    t = omp_get_wtime() - t;
    printf("threads=%d MB=%.0f  %.1f ns per load per thread  (%.1f M loads/s total)\n", omp_get_max_threads(), n * 64.0 / 1e6, t * 1e9 / steps, omp_get_max_threads() * steps / t / 1e6);
    return sink == 1;
}

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <omp.h>
#include <stdint.h>
// Copy-and-scale (STREAM "scale") over arrays of N doubles, 1 or more threads.
int main(int argc, char **argv) {
    size_t n = (size_t)atol(argv[1]);
    int reps = atoi(argv[2]);
    double *a = malloc(n * sizeof(double)), *b = malloc(n * sizeof(double));
    #pragma omp parallel for schedule(static)
    for (size_t i = 0; i < n; i++) { a[i] = (double)i; b[i] = 0; }
    double best = 1e30;
    for (int r = 0; r < reps; r++) {
        double t = omp_get_wtime();
        #pragma omp parallel for schedule(static)
        for (size_t i = 0; i < n; i++) b[i] = 1.000001 * a[i];
        t = omp_get_wtime() - t;
        if (t < best) best = t;
    }
    printf("threads=%d n=%zu MB=%.0f best=%.2f ms  %.2f GB/s (read+write)\n", omp_get_max_threads(), n, 16.0 * n / 1e6, best * 1e3, 16.0 * n / best / 1e9);
    return b[n / 2] > 0 ? 0 : 1;
}

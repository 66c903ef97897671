// Streaming read bandwidth, 1 or 2 threads, each over its own 64 MB buffer (sum of doubles).
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#define N (8u << 20) /* doubles: 64 MB */
static double *bufs[2];
static double sums[2];
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + t.tv_nsec * 1e-9; }
static void *run(void *arg) {
    long k = (long)arg; double *b = bufs[k]; double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
    for (int rep = 0; rep < 100; rep++)
        for (size_t i = 0; i < N; i += 4) { s0 += b[i]; s1 += b[i + 1]; s2 += b[i + 2]; s3 += b[i + 3]; }
    sums[k] = s0 + s1 + s2 + s3; return 0;
}
int main(int argc, char **argv) {
    int threads = atoi(argv[1]);
    for (int k = 0; k < 2; k++) { bufs[k] = malloc(N * sizeof(double)); for (size_t i = 0; i < N; i++) bufs[k][i] = i * 1e-9; }
    double t0 = now(); pthread_t th[2];
    for (long k = 0; k < threads; k++) pthread_create(&th[k], 0, run, (void *)k);
    for (int k = 0; k < threads; k++) pthread_join(th[k], 0);
    double dt = now() - t0;
    printf("threads %d: %.2f s, %.1f GB/s total, %.1f GB/s per thread (%g)\n", threads, dt, threads * 100.0 * N * 8 / dt / 1e9, 100.0 * N * 8 / dt / 1e9, sums[0] + sums[1]);
}

// Pointer chase over a random cyclic permutation of 64-byte lines in 2 MiB huge pages: ns per
// dependent load, by working-set size (BENCHMARKS.md, 2026-12-25 late morning). gcc -O2.
#include <stdio.h>
#include <stdlib.h>
#include <stdint.h>
#include <time.h>
#include <sys/mman.h>
// Pointer chase over a random cyclic permutation of 64-byte lines: ns per dependent load.
int main(int argc, char **argv) {
  size_t sizes[] = {1<<16, 1<<18, 1<<19, 1<<20, 1<<21, 1<<22, 1<<23, 1<<24, 1<<25, 1<<26, 1<<27, 1<<28};
  for (int s = 0; s < 12; s++) {
    size_t n = sizes[s] / 64;
    uint64_t *a = aligned_alloc(2097152, (n * 64 + 2097151) / 2097152 * 2097152); madvise(a, (n * 64 + 2097151) / 2097152 * 2097152, MADV_HUGEPAGE);
    size_t *perm = malloc(n * sizeof(size_t));
    for (size_t i = 0; i < n; i++) perm[i] = i;
    srand(1);
    for (size_t i = n - 1; i > 0; i--) { size_t j = ((size_t)rand() * 65536 + rand()) % (i + 1); size_t t = perm[i]; perm[i] = perm[j]; perm[j] = t; }
    for (size_t i = 0; i < n; i++) a[perm[i] * 8] = perm[(i + 1) % n] * 8;
    size_t p = perm[0] * 8, steps = 20000000;
    for (size_t i = 0; i < n; i++) p = a[p];
    struct timespec t0, t1; clock_gettime(CLOCK_MONOTONIC, &t0);
    for (size_t i = 0; i < steps; i++) p = a[p];
    clock_gettime(CLOCK_MONOTONIC, &t1);
    double ns = ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / steps;
    printf("%8zu KiB: %6.1f ns per load (%zu)\n", sizes[s] / 1024, ns, p & 1);
    free(a); free(perm);
  }
}

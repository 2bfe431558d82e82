// Random loads over 64 MiB: independent, with a software prefetch 16 ahead, and dependent (each
// index from the last value): how many misses the memory overlaps. gcc -O2.
#include <stdio.h>
#include <stdlib.h>
#include <stdint.h>
#include <time.h>
#include <sys/mman.h>
static double now(){struct timespec t;clock_gettime(CLOCK_MONOTONIC,&t);return t.tv_sec+t.tv_nsec*1e-9;}
int main(){
  size_t bytes=64<<20, n=bytes/64, m=20000000;
  uint64_t *a=aligned_alloc(1<<21,bytes); madvise(a,bytes,MADV_HUGEPAGE);
  for(size_t i=0;i<n*8;i++)a[i]=i;
  uint32_t *idx=malloc(m*4); srand(2); for(size_t i=0;i<m;i++) idx[i]=(((size_t)rand()<<16)^rand())%n;
  uint64_t s=0; double t0=now();
  for(size_t i=0;i<m;i++) s+=a[idx[i]*8];
  double t1=now();
  for(size_t i=0;i<m;i++){ __builtin_prefetch(&a[idx[(i+16)%m]*8]); s+=a[idx[i]*8]; }
  double t2=now();
  // dependent chain: next index depends on loaded value
  size_t p=0; for(size_t i=0;i<m;i++){ p=(a[p*8]*2654435761u+idx[i])%n; }
  double t3=now();
  printf("independent %.1f ns/load, with prefetch %.1f ns/load, dependent %.1f ns/load (%lu %zu)\n",(t1-t0)/m*1e9,(t2-t1)/m*1e9,(t3-t2)/m*1e9,s&1,p&1);
}

// Trivially parallel arithmetic (no memory traffic): a fixed amount of work on one thread, then
// the same total split over two threads. A control for the VM's own two-core speedup.
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static long per;
static double now(){struct timespec t;clock_gettime(CLOCK_MONOTONIC,&t);return t.tv_sec+t.tv_nsec*1e-9;}
static void* spin(void* out){
  double x=1.0; for(long i=0;i<per;i++) x=x*1.0000001+1e-9;
  *(double*)out=x; return 0;}
int main(int argc,char**argv){
  long total=atol(argv[1])*1000000L; int rounds=atoi(argv[2]); double sink[2];
  for(int r=0;r<rounds;r++){
    double t[3];
    for(int th=1;th<=2;th++){
      per=total/th; pthread_t h[2]; double t0=now();
      for(int k=0;k<th;k++)pthread_create(&h[k],0,spin,&sink[k]);
      for(int k=0;k<th;k++)pthread_join(h[k],0);
      t[th]=now()-t0;
    }
    printf("round %d: one thread %.1f ms, two threads %.1f ms, speedup %.2fx\n",r+1,t[1]*1e3,t[2]*1e3,t[1]/t[2]);
  }
  return sink[0]<0;
}

#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>
static size_t per;
static double now(){struct timespec t;clock_gettime(CLOCK_MONOTONIC,&t);return t.tv_sec+t.tv_nsec*1e-9;}
static void* touch(void* arg){
  char* p=mmap(0,per,PROT_READ|PROT_WRITE,MAP_PRIVATE|MAP_ANONYMOUS,-1,0);
  if(getenv("HUGE"))madvise(p,per,MADV_HUGEPAGE);
  for(size_t i=0;i<per;i+=4096)p[i]=1;
  munmap(p,per);return 0;}
int main(int argc,char**argv){
  size_t total=(size_t)atoi(argv[1])<<20; int rounds=atoi(argv[2]);
  for(int r=0;r<rounds;r++){
    for(int th=1;th<=2;th++){
      per=total/th; pthread_t t[2]; double t0=now();
      for(int k=0;k<th;k++)pthread_create(&t[k],0,touch,0);
      for(int k=0;k<th;k++)pthread_join(t[k],0);
      double dt=now()-t0; printf("threads %d: %.1f ms (%.2f us a page)\n",th,dt*1e3,dt*1e6/(total/4096));
    }
  }
}

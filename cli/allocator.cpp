// The process's allocator: jemalloc, told through its compiled-in configuration string (read at the first
// allocation, before main) to back its arenas with transparent huge pages (madvise(MADV_HUGEPAGE)).
//
// Why: a bake touches tens of MiB once (the parsed mesh, the triangle records, the driver's copy of them, the
// tile readbacks). On the virtual machines CI and users' 2-core boxes run on, a 4 KiB page fault costs
// microseconds (perf on such a VM: a third of a bunny bake's CPU time in the fault handler); with 2 MiB pages
// that cost all but goes. glibc's malloc only does this with GLIBC_TUNABLES=glibc.malloc.hugetlb=1 in the
// environment, which a program cannot set for itself. The kernel decides in the end: with THP "never" this is a
// no-op. scripts/bench.sh measures the effect (whole-process table); the README has the figures.
extern "C"
{
const char* malloc_conf = "thp:always,metadata_thp:auto";
}

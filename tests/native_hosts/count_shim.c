/*
 * count_shim.c -- LD_PRELOAD library that counts heap and file calls while armed (a test tool).
 *
 * Interposes malloc, calloc, realloc, free, posix_memalign, aligned_alloc, memalign and the calls
 * that open, create or rename files (open, open64, openat, openat64, creat, fopen, fopen64,
 * freopen, rename, mkdir). The heap calls forward to glibc's __libc_* entry points (no dlsym, so
 * no recursion through calloc); the file calls forward to the next definition (dlsym RTLD_NEXT).
 * A host arms and reads the counters through shim_arm() and shim_counts(), found with dlsym: they
 * count the calls of the thread that armed them only. shim_watch() and shim_other_counts() count, while
 * watching, the calls of every other thread (those the FMU starts), apart.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <sys/stat.h>
#include <sys/types.h>

extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);
extern void __libc_free(void *);
extern void *__libc_memalign(size_t, size_t);

/* initial-exec: a preloaded library's thread-local variables live in static TLS, so reading them calls
 * nothing (no __tls_get_addr, which may allocate) */
#define LOCAL __thread __attribute__((tls_model("initial-exec")))
static LOCAL int armed; /* this thread counts its calls */
static LOCAL int host;  /* this thread is the host's (it called shim_arm) */
static volatile int watching;
static long heap_calls, file_calls;   /* the armed thread's */
static long other_heap, other_files;  /* the other threads', while watching */

void shim_arm(int on) { armed = on; host = 1; }
void shim_counts(long *heap, long *files) { *heap = heap_calls; *files = file_calls; }
void shim_watch(int on) { watching = on; }
void shim_other_counts(long *heap, long *files)
{
    *heap = __atomic_load_n(&other_heap, __ATOMIC_SEQ_CST);
    *files = __atomic_load_n(&other_files, __ATOMIC_SEQ_CST);
}

#define COUNT(mine, others)                                                   \
    do {                                                                      \
        if (armed) mine++;                                                    \
        else if (watching && !host) __atomic_add_fetch(&others, 1, __ATOMIC_SEQ_CST); \
    } while (0)
#define HEAP() COUNT(heap_calls, other_heap)
#define FILES() COUNT(file_calls, other_files)

void *malloc(size_t n) { HEAP(); return __libc_malloc(n); }
void *calloc(size_t a, size_t b) { HEAP(); return __libc_calloc(a, b); }
void *realloc(void *p, size_t n) { HEAP(); return __libc_realloc(p, n); }
void free(void *p) { if (p) HEAP(); __libc_free(p); }
void *memalign(size_t a, size_t n) { HEAP(); return __libc_memalign(a, n); }
void *aligned_alloc(size_t a, size_t n) { HEAP(); return __libc_memalign(a, n); }
int posix_memalign(void **out, size_t a, size_t n)
{
    void *p;
    HEAP();
    p = __libc_memalign(a, n);
    if (p == NULL) return 12; /* ENOMEM */
    *out = p;
    return 0;
}

#define NEXT(type, name) static type next_##name; if (!next_##name) next_##name = (type)dlsym(RTLD_NEXT, #name)

typedef int (*open_t)(const char *, int, ...);
typedef int (*openat_t)(int, const char *, int, ...);
typedef int (*creat_t)(const char *, mode_t);
typedef FILE *(*fopen_t)(const char *, const char *);
typedef FILE *(*freopen_t)(const char *, const char *, FILE *);
typedef int (*rename_t)(const char *, const char *);
typedef int (*mkdir_t)(const char *, mode_t);

static mode_t mode_arg(int flags, va_list ap) { return (flags & O_CREAT) ? (mode_t)va_arg(ap, int) : 0; }

int open(const char *path, int flags, ...)
{
    va_list ap;
    mode_t m;
    NEXT(open_t, open);
    va_start(ap, flags);
    m = mode_arg(flags, ap);
    va_end(ap);
    FILES();
    return next_open(path, flags, m);
}

int open64(const char *path, int flags, ...)
{
    va_list ap;
    mode_t m;
    NEXT(open_t, open64);
    va_start(ap, flags);
    m = mode_arg(flags, ap);
    va_end(ap);
    FILES();
    return next_open64(path, flags, m);
}

int openat(int dir, const char *path, int flags, ...)
{
    va_list ap;
    mode_t m;
    NEXT(openat_t, openat);
    va_start(ap, flags);
    m = mode_arg(flags, ap);
    va_end(ap);
    FILES();
    return next_openat(dir, path, flags, m);
}

int openat64(int dir, const char *path, int flags, ...)
{
    va_list ap;
    mode_t m;
    NEXT(openat_t, openat64);
    va_start(ap, flags);
    m = mode_arg(flags, ap);
    va_end(ap);
    FILES();
    return next_openat64(dir, path, flags, m);
}

int creat(const char *path, mode_t m) { NEXT(creat_t, creat); FILES(); return next_creat(path, m); }
FILE *fopen(const char *path, const char *mode) { NEXT(fopen_t, fopen); FILES(); return next_fopen(path, mode); }
FILE *fopen64(const char *path, const char *mode) { NEXT(fopen_t, fopen64); FILES(); return next_fopen64(path, mode); }
FILE *freopen(const char *path, const char *mode, FILE *f)
{
    NEXT(freopen_t, freopen);
    FILES();
    return next_freopen(path, mode, f);
}
int rename(const char *a, const char *b) { NEXT(rename_t, rename); FILES(); return next_rename(a, b); }
int mkdir(const char *path, mode_t m) { NEXT(mkdir_t, mkdir); FILES(); return next_mkdir(path, m); }

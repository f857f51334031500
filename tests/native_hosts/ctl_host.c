/*
 * ctl_host.c -- one trial of an FMI 2.0 controller FMU from C, counting what each fmi2DoStep does.
 *
 *   ctl_host LIB GUID IN.csv STATE_FILE STEPS DT VR_POSITION VR_COMMAND VR_STATE_FILE
 *
 * Run under LD_PRELOAD=count_shim.so. The positions (IN.csv: time,position_m) are read first; then
 * every step is fmi2SetReal(position), fmi2DoStep, fmi2GetReal(command) with the shim's counters
 * armed, and the host's own allocateMemory/freeMemory callbacks count too. Prints one line:
 *   steps N heap H files F callbacks C last_heap h last_files f last_callbacks c other_heap oh other_files of
 *   terminate OK|error python no|yes
 * (H, F, C: calls of the host's thread during steps 0 .. N-2; h, f, c: during the last step; oh, of: calls of
 * the FMU's own threads from the last step until fmi2FreeInstance has returned; terminate: fmi2Terminate's
 * status).
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"

static int counting;
static long callbacks;

static void *count_alloc(size_t n, size_t size) { if (counting) callbacks++; return calloc(n, size); }
static void count_free(void *p) { if (counting && p) callbacks++; free(p); }

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s %d %s] ", name, (int)status, category);
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

#define LOAD(T, f) T *f = (T *)dlsym(lib, #f); if (!f) { fprintf(stderr, "missing %s\n", #f); return 2; }
#define OK(call) if ((call) != fmi2OK) { fprintf(stderr, "failed: %s\n", #call); return 3; }

int main(int argc, char **argv)
{
    fmi2CallbackFunctions cb = {logger, count_alloc, count_free, NULL, NULL};
    void (*arm)(int);
    void (*counts)(long *, long *), (*watch)(int), (*other_counts)(long *, long *);
    void *lib;
    fmi2Component c;
    fmi2ValueReference vr_y, vr_u, vr_file;
    fmi2String state_file;
    double dt, *y, u, t;
    long n, k, heap = 0, files = 0, cbs = 0, h0, f0, h1, f1, last_h = 0, last_f = 0, last_c = 0, oh, of;
    char line[512];
    FILE *in, *maps;
    int python = 0, terminated;
    if (argc != 10) {
        fprintf(stderr, "usage: ctl_host LIB GUID IN.csv STATE_FILE STEPS DT VR_POSITION VR_COMMAND VR_STATE_FILE\n");
        return 1;
    }
    arm = (void (*)(int))dlsym(RTLD_DEFAULT, "shim_arm");
    counts = (void (*)(long *, long *))dlsym(RTLD_DEFAULT, "shim_counts");
    watch = (void (*)(int))dlsym(RTLD_DEFAULT, "shim_watch");
    other_counts = (void (*)(long *, long *))dlsym(RTLD_DEFAULT, "shim_other_counts");
    if (!arm || !counts || !watch || !other_counts) {
        fprintf(stderr, "run me with LD_PRELOAD=count_shim.so\n");
        return 2;
    }
    state_file = argv[4];
    n = atol(argv[5]);
    dt = atof(argv[6]);
    vr_y = (fmi2ValueReference)atoi(argv[7]);
    vr_u = (fmi2ValueReference)atoi(argv[8]);
    vr_file = (fmi2ValueReference)atoi(argv[9]);
    y = (double *)calloc((size_t)n, sizeof *y);
    in = fopen(argv[3], "r");
    if (!y || !in || !fgets(line, sizeof line, in)) return 5;
    for (k = 0; k < n && fgets(line, sizeof line, in); k++) {
        if (sscanf(line, "%lf,%lf", &t, &y[k]) != 2) return 6;
    }
    fclose(in);
    if (k != n) return 6;
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 2;
    }
    {
        LOAD(fmi2InstantiateTYPE, fmi2Instantiate)
        LOAD(fmi2SetupExperimentTYPE, fmi2SetupExperiment)
        LOAD(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode)
        LOAD(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode)
        LOAD(fmi2GetRealTYPE, fmi2GetReal)
        LOAD(fmi2SetRealTYPE, fmi2SetReal)
        LOAD(fmi2SetStringTYPE, fmi2SetString)
        LOAD(fmi2DoStepTYPE, fmi2DoStep)
        LOAD(fmi2TerminateTYPE, fmi2Terminate)
        LOAD(fmi2FreeInstanceTYPE, fmi2FreeInstance)
        c = fmi2Instantiate("host", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
        if (!c) return 3;
        OK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
        OK(fmi2EnterInitializationMode(c))
        OK(fmi2SetString(c, &vr_file, 1, &state_file))
        OK(fmi2ExitInitializationMode(c))
        for (k = 0; k < n; k++) {
            long before = callbacks;
            fmi2Status st;
            if (k == n - 1) watch(1);
            counts(&h0, &f0);
            counting = 1;
            arm(1);
            fmi2SetReal(c, &vr_y, 1, &y[k]);
            st = fmi2DoStep(c, k * dt, dt, fmi2True);
            fmi2GetReal(c, &vr_u, 1, &u);
            arm(0);
            counting = 0;
            counts(&h1, &f1);
            if (st != fmi2OK) {
                fprintf(stderr, "fmi2DoStep failed at step %ld\n", k);
                return 4;
            }
            if (k < n - 1) {
                heap += h1 - h0, files += f1 - f0, cbs += callbacks - before;
            } else {
                last_h = h1 - h0, last_f = f1 - f0, last_c = callbacks - before;
            }
        }
        terminated = fmi2Terminate(c) == fmi2OK;
        fmi2FreeInstance(c);
        watch(0);
        other_counts(&oh, &of);
    }
    maps = fopen("/proc/self/maps", "r");
    while (maps && fgets(line, sizeof line, maps)) {
        if (strstr(line, "python")) python = 1;
    }
    if (maps) fclose(maps);
    printf("steps %ld heap %ld files %ld callbacks %ld last_heap %ld last_files %ld last_callbacks %ld other_heap %ld "
           "other_files %ld terminate %s python %s\n", n, heap, files, cbs, last_h, last_f, last_c, oh, of,
           terminated ? "OK" : "error", python ? "yes" : "no");
    free(y);
    return 0;
}

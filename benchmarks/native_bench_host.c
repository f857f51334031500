/*
 * native_bench_host.c -- cost per fmi2DoStep of an FMI 2.0 co-simulation FMU from C (no Python).
 *
 *   native_bench_host LIB GUID VR_COMMAND VR_POSITION STEPS DT FRICTION(0|1) VR_COULOMB VR_STRIBECK
 *
 * Each step: fmi2SetReal(command), fmi2DoStep(dt), fmi2GetReal(position), as a master does.
 * Prints "ns_per_step <value> checksum <sum of positions>".
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "fmi2FunctionTypes.h" /* the official FMI 2.0 header (fmpy/c-code) */

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    fprintf(stderr, "[%s %d %s] %s\n", name, (int)status, category, message);
}

#define LOAD(T, f)                                      \
    T *f = (T *)dlsym(lib, #f);                         \
    if (!f) {                                           \
        fprintf(stderr, "missing %s\n", #f);            \
        return 2;                                       \
    }

int main(int argc, char **argv)
{
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference vr_u, vr_y, vr_f[2];
    double dt, zero[2] = {0.0, 0.0}, y, sum = 0.0;
    long steps, k;
    struct timespec t0, t1;
    void *lib;
    fmi2Component c;
    if (argc != 10) {
        fprintf(stderr, "usage: LIB GUID VR_COMMAND VR_POSITION STEPS DT FRICTION VR_COULOMB VR_STRIBECK\n");
        return 1;
    }
    vr_u = (fmi2ValueReference)atoi(argv[3]);
    vr_y = (fmi2ValueReference)atoi(argv[4]);
    steps = atol(argv[5]);
    dt = atof(argv[6]);
    vr_f[0] = (fmi2ValueReference)atoi(argv[8]);
    vr_f[1] = (fmi2ValueReference)atoi(argv[9]);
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
        LOAD(fmi2DoStepTYPE, fmi2DoStep)
        LOAD(fmi2FreeInstanceTYPE, fmi2FreeInstance)
        c = fmi2Instantiate("bench", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
        if (!c) {
            return 3;
        }
        fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        if (atoi(argv[7]) == 0) {
            fmi2SetReal(c, vr_f, 2, zero);
        }
        fmi2EnterInitializationMode(c);
        if (fmi2ExitInitializationMode(c) != fmi2OK) {
            return 3;
        }
        clock_gettime(CLOCK_MONOTONIC, &t0);
        for (k = 0; k < steps; k++) {
            /* a 500 um move every 2 ms, back and forth: the friction path keeps working */
            double u = ((k / 200) % 2) ? 0.0 : 500e-6;
            fmi2SetReal(c, &vr_u, 1, &u);
            if (fmi2DoStep(c, k * dt, dt, fmi2True) != fmi2OK) {
                return 4;
            }
            fmi2GetReal(c, &vr_y, 1, &y);
            sum += y;
        }
        clock_gettime(CLOCK_MONOTONIC, &t1);
        fmi2FreeInstance(c);
    }
    printf("ns_per_step %.1f checksum %.17g\n",
           ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / (double)steps, sum);
    dlclose(lib);
    return 0;
}

/*
 * native_bench_host.c -- cost per fmi2DoStep of FMI 2.0 co-simulation FMUs from C (no Python).
 *
 * Plant alone:
 *   native_bench_host LIB GUID VR_COMMAND VR_POSITION STEPS DT FRICTION(0|1) VR_COULOMB VR_STRIBECK
 * Each step: fmi2SetReal(command), fmi2DoStep(dt), fmi2GetReal(position), as a master does.
 * Prints "ns_per_step <value> checksum <sum of positions>".
 *
 * Plant and controller, whole trials as ffc cosim runs them:
 *   native_bench_host pair PLANT_LIB PLANT_GUID CTL_LIB CTL_GUID TRIALS STEPS DT FRICTION(0|1) STATE_FILE
 *                     VR_P_COMMAND VR_P_POSITION VR_COULOMB VR_STRIBECK VR_C_POSITION VR_C_COMMAND VR_C_STATE_FILE
 *                     [VR_C_UPDATE_LAW UPDATE_LAW]
 * Every trial instantiates and initializes both FMUs (the controller continuing from STATE_FILE, or
 * without one when STATE_FILE is "-"), then per step: y = plant position; controller position <- y;
 * u = controller command; plant command <- u; fmi2DoStep on the plant, then on the controller (the
 * order of ffc.cosim.run_trial), each step timed with CLOCK_MONOTONIC (one clock read per step, its end the next
 * step's start, the loop's bookkeeping included); then terminates and frees both.
 * Prints one line per trial:
 *   trial K steps N loop_s S median_ns M worst_ns W worst_before_last_ns V last_ns L end_ns E
 * (the last step ends the trial: the controller's learning update, and the hand-over of the state file to
 * its writer thread; E: fmi2Terminate + fmi2FreeInstance of both FMUs, which wait for that file).
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2FunctionTypes.h" /* the official FMI 2.0 header (fmpy/c-code) */

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    if (status >= fmi2Warning) {
        fprintf(stderr, "[%s %d %s] %s\n", name, (int)status, category, message);
    }
}

typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2SetStringTYPE *set_string;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
} Api;

static int load(const char *path, Api *api)
{
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return -1;
    }
#define SYM(field, name)                                               \
    if (!(*(void **)&api->field = dlsym(lib, name))) {                 \
        fprintf(stderr, "missing %s in %s\n", name, path);             \
        return -1;                                                     \
    }
    SYM(instantiate, "fmi2Instantiate")
    SYM(setup, "fmi2SetupExperiment")
    SYM(enter, "fmi2EnterInitializationMode")
    SYM(exit_init, "fmi2ExitInitializationMode")
    SYM(get_real, "fmi2GetReal")
    SYM(set_real, "fmi2SetReal")
    SYM(set_string, "fmi2SetString")
    SYM(do_step, "fmi2DoStep")
    SYM(terminate, "fmi2Terminate")
    SYM(free_instance, "fmi2FreeInstance")
#undef SYM
    return 0;
}

static double now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec * 1e9 + t.tv_nsec;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static int plant_alone(int argc, char **argv)
{
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference vr_u, vr_y, vr_f[2];
    double dt, zero[2] = {0.0, 0.0}, y, sum = 0.0, t0, t1;
    long steps, k;
    Api p;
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
    if (load(argv[1], &p) != 0) return 2;
    c = p.instantiate("bench", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
    if (!c) return 3;
    p.setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    if (atoi(argv[7]) == 0) p.set_real(c, vr_f, 2, zero);
    p.enter(c);
    if (p.exit_init(c) != fmi2OK) return 3;
    t0 = now_ns();
    for (k = 0; k < steps; k++) {
        /* a 500 um move every 2 ms, back and forth: the friction path keeps working */
        double u = ((k / 200) % 2) ? 0.0 : 500e-6;
        p.set_real(c, &vr_u, 1, &u);
        if (p.do_step(c, k * dt, dt, fmi2True) != fmi2OK) return 4;
        p.get_real(c, &vr_y, 1, &y);
        sum += y;
    }
    t1 = now_ns();
    p.free_instance(c);
    printf("ns_per_step %.1f checksum %.17g\n", (t1 - t0) / (double)steps, sum);
    return 0;
}

static int pair(int argc, char **argv)
{
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    Api p, q;
    fmi2ValueReference vr_pu, vr_py, vr_f[2], vr_cy, vr_cu, vr_cfile, vr_claw = 0;
    fmi2String law = NULL;
    double dt, zero[2] = {0.0, 0.0}, *ns;
    long trials, steps, trial, k;
    int friction;
    fmi2String state;
    if (argc != 18 && argc != 20) {
        fprintf(stderr, "usage: pair PLANT_LIB PLANT_GUID CTL_LIB CTL_GUID TRIALS STEPS DT FRICTION STATE_FILE "
                        "VR_P_COMMAND VR_P_POSITION VR_COULOMB VR_STRIBECK VR_C_POSITION VR_C_COMMAND VR_C_STATE "
                        "[VR_C_UPDATE_LAW UPDATE_LAW]\n");
        return 1;
    }
    trials = atol(argv[6]);
    steps = atol(argv[7]);
    dt = atof(argv[8]);
    friction = atoi(argv[9]);
    state = strcmp(argv[10], "-") == 0 ? "" : argv[10];
    vr_pu = (fmi2ValueReference)atoi(argv[11]);
    vr_py = (fmi2ValueReference)atoi(argv[12]);
    vr_f[0] = (fmi2ValueReference)atoi(argv[13]);
    vr_f[1] = (fmi2ValueReference)atoi(argv[14]);
    vr_cy = (fmi2ValueReference)atoi(argv[15]);
    vr_cu = (fmi2ValueReference)atoi(argv[16]);
    vr_cfile = (fmi2ValueReference)atoi(argv[17]);
    if (argc == 20) {
        vr_claw = (fmi2ValueReference)atoi(argv[18]);
        law = argv[19];
    }
    ns = (double *)malloc((size_t)steps * sizeof *ns);
    if (!ns || load(argv[2], &p) != 0 || load(argv[4], &q) != 0) return 2;
    for (trial = 0; trial < trials; trial++) {
        fmi2Component plant = p.instantiate("plant", fmi2CoSimulation, argv[3], "", &cb, fmi2False, fmi2False);
        fmi2Component ctl = q.instantiate("controller", fmi2CoSimulation, argv[5], "", &cb, fmi2False, fmi2False);
        double y, u, t0, t_loop, worst = 0.0, worst_before_last = 0.0;
        if (!plant || !ctl) return 3;
        p.setup(plant, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        q.setup(ctl, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        if (!friction) p.set_real(plant, vr_f, 2, zero);
        q.set_string(ctl, &vr_cfile, 1, &state);
        if (law != NULL) q.set_string(ctl, &vr_claw, 1, &law);
        p.enter(plant);
        q.enter(ctl);
        if (p.exit_init(plant) != fmi2OK || q.exit_init(ctl) != fmi2OK) return 3;
        t_loop = t0 = now_ns();
        for (k = 0; k < steps; k++) {
            double tk = k * dt, t1;
            p.get_real(plant, &vr_py, 1, &y);
            q.set_real(ctl, &vr_cy, 1, &y);
            q.get_real(ctl, &vr_cu, 1, &u);
            p.set_real(plant, &vr_pu, 1, &u);
            if (p.do_step(plant, tk, dt, fmi2True) != fmi2OK || q.do_step(ctl, tk, dt, fmi2True) != fmi2OK) {
                fprintf(stderr, "a step failed at sample %ld of trial %ld\n", k, trial);
                return 4;
            }
            t1 = now_ns(); /* one clock read per step: this step's end is the next one's start */
            ns[k] = t1 - t0;
            t0 = t1;
            if (ns[k] > worst) worst = ns[k];
            if (k < steps - 1 && ns[k] > worst_before_last) worst_before_last = ns[k];
        }
        t_loop = t0 - t_loop;
        t0 = now_ns();
        if (p.terminate(plant) != fmi2OK || q.terminate(ctl) != fmi2OK) {
            fprintf(stderr, "fmi2Terminate failed in trial %ld\n", trial);
            return 4;
        }
        p.free_instance(plant);
        q.free_instance(ctl);
        t0 = now_ns() - t0;
        {
            double last = ns[steps - 1];
            qsort(ns, (size_t)steps, sizeof *ns, cmp_double);
            printf("trial %ld steps %ld loop_s %.9f median_ns %.1f worst_ns %.1f worst_before_last_ns %.1f "
                   "last_ns %.1f end_ns %.1f\n", trial, steps, t_loop * 1e-9, ns[steps / 2], worst, worst_before_last,
                   last, t0);
        }
    }
    free(ns);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc > 1 && strcmp(argv[1], "pair") == 0) {
        return pair(argc, argv);
    }
    return plant_alone(argc, argv);
}

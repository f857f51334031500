/*
 * stage_fmi2.c -- the FMI 2.0 co-simulation interface of the native stage plant.
 *
 * One instance is one Instance struct allocated through the host's
 * allocateMemory; nothing here is global and mutable, so instances in one
 * process are independent. The life cycle follows the FMI 2.0 state machine
 * (instantiated -> initialization mode -> step mode -> terminated; any
 * fmi2Error from the plant puts the instance in the error state, from which
 * fmi2Reset, fmi2SetFMUstate, fmi2Get* and fmi2FreeInstance are allowed).
 * Calls made in the wrong state, or naming unknown variables, are refused
 * with fmi2Error and a logged reason and change nothing.
 *
 * Errors and warnings are always sent to the logger; category "logAll"
 * (informational messages) only after fmi2SetDebugLogging turns it on.
 */
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_common.h" /* the FMI 2.0 states and logging (with the official header, shipped in sources/) */
#include "model_data.h"   /* the modal data; includes plant_engine.h, the stage's equations */

#define SNAPSHOT_MAGIC 0x46464353u /* "FFCS" */
static const char SERIAL_TAG[8] = {'F', 'F', 'C', 'S', 'T', 'A', 'T', '2'};

/* Everything an fmi2FMUstate saves. The members before `st` are plain values (copied with
 * memcpy up to offsetof(Snapshot, st)); st owns its arrays. */
typedef struct {
    unsigned magic;
    Phase phase;
    double start_time;
    double real[MD_N_REAL];
    int integer[MD_N_INTEGER];
    int configured;
    PlantParameters params;   /* what the plant was configured with */
    unsigned long long trial; /* selects the measurement noise draw */
    long long sample;         /* communication points passed: the index of the measurement noise */
    PlantState st;
} Snapshot;
#define SNAPSHOT_HEAD offsetof(Snapshot, st)

typedef struct {
    Fmu2Log log; /* the host's logger (the official struct has const members: copied one by one), the name */
    PlantAllocator alloc;
    Snapshot s;
    PlantModel model;      /* built from s.params when model_ready */
    int model_ready;
    PlantStepCache cache;  /* the model's exact steps; cleared whenever the model is rebuilt */
    double out[2];         /* position, velocity after the last doStep (plant_step computes them) */
    int out_valid;         /* out is the current state's: cleared where st or the model change otherwise */
} Instance;

/* ------------------------------------------------------------------ numbers in messages */
#define NUM_LEN 32
/* x with the fewest significant digits (15 to 17) that read back as x */
static void format_double(double x, char buf[NUM_LEN])
{
    int prec;
    if (isnan(x)) { /* printf may write "-nan" (the sign of inf - inf); Python's repr and strtod say "nan" */
        snprintf(buf, NUM_LEN, "nan");
        return;
    }
    for (prec = 15; prec <= 17; prec++) {
        snprintf(buf, NUM_LEN, "%.*g", prec, x);
        if (strtod(buf, NULL) == x) {
            return;
        }
    }
}

/* ------------------------------------------------------------------ measurement noise */
static unsigned long long mix64(unsigned long long z)
{
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

#define GOLDEN 0x9E3779B97F4A7C15ULL
#define NOISE_PI 3.141592653589793

/* The k-th standard normal of the measurement noise for (seed, trial): SplitMix64 (Steele, Lea and
 * Flood 2014) from a state keyed by (seed, trial); sample k uses outputs 2k+1 and 2k+2 and the
 * cosine branch of Box-Muller. Counter based: no stream state. (ffc/native/noise.py writes it out.) */
static double fmu_noise(unsigned long long seed, unsigned long long trial, unsigned long long k)
{
    unsigned long long key = mix64(mix64(seed * GOLDEN + 1ULL) ^ mix64(trial * GOLDEN + 2ULL));
    unsigned long long r1 = mix64(key + (2ULL * k + 1ULL) * GOLDEN);
    unsigned long long r2 = mix64(key + (2ULL * k + 2ULL) * GOLDEN);
    double u1 = ((double)(r1 >> 11) + 1.0) * (1.0 / 9007199254740992.0); /* (0, 1] */
    double u2 = (double)(r2 >> 11) * (1.0 / 9007199254740992.0);        /* [0, 1) */
    return sqrt(-2.0 * log(u1)) * cos(2.0 * NOISE_PI * u2);
}

/* ------------------------------------------------------------------ logging */
#define LOG_ERROR(in, ...) fmu2_logf(&(in)->log, fmi2Error, CAT_ERROR, __VA_ARGS__)

#define CHECK(c, function, phases)                                \
    Instance *in = (Instance *)(c);                               \
    if (in == NULL) {                                             \
        return fmi2Error;                                         \
    }                                                             \
    if (!fmu2_allowed(&in->log, in->s.phase, function, phases)) { \
        return fmi2Error;                                         \
    }

/* ------------------------------------------------------------------ values */
static void load_start_values(Snapshot *s)
{
    int i;
    for (i = 0; i < MD_N_REAL; i++) {
        s->real[i] = MD_REAL[i].start;
    }
    for (i = 0; i < MD_N_INTEGER; i++) {
        s->integer[i] = MD_INTEGER[i].start;
    }
}

static void drop_model(Instance *in)
{
    if (in->model_ready) {
        plant_model_release(&in->model);
    }
    in->model_ready = 0;
    plant_cache_clear(&in->cache);
}

/* (Re)build the model for s.params unless it is built for them already; 0 on success. */
static int ensure_model(Instance *in)
{
    if (in->model_ready && memcmp(&in->model.p, &in->s.params, sizeof(PlantParameters)) == 0) {
        return 0;
    }
    drop_model(in);
    if (plant_model_init(&in->model, &MD_MODAL, &in->s.params, &in->alloc) != PLANT_OK) {
        return -1;
    }
    in->model_ready = 1;
    return 0;
}

static void start_over(Instance *in)
{
    memset(&in->s, 0, SNAPSHOT_HEAD);
    in->s.magic = SNAPSHOT_MAGIC;
    in->s.phase = PHASE_INSTANTIATED;
    load_start_values(&in->s);
    plant_state_reset(&in->s.st);
    drop_model(in);
}

static double real_value(const Instance *in, unsigned vr)
{
    int live = in->s.configured && in->model_ready && in->s.phase != PHASE_INSTANTIATED &&
               in->s.phase != PHASE_INITIALIZATION;
    if (vr == MD_VR_position_m) {
        double noise = 0.0, y;
        if (!live) {
            return MD_REAL[vr].start;
        }
        if (in->s.params.noise_std_m > 0) {
            noise = in->s.params.noise_std_m *
                    fmu_noise(in->s.params.noise_seed, in->s.trial, (unsigned long long)in->s.sample);
        }
        y = in->out_valid ? in->out[0] : plant_position(&in->model, &in->s.st);
        return plant_measure(&in->model, y, noise);
    }
    if (vr == MD_VR_velocity_m_s) {
        if (!live) {
            return MD_REAL[vr].start;
        }
        return in->out_valid ? in->out[1] : plant_velocity(&in->model, &in->s.st);
    }
    return in->s.real[vr];
}

/* All parameter problems are logged (not only the first); 0 when there are none. */
static int check_parameters(const Instance *in)
{
    int i, bad = 0;
    for (i = 0; i < MD_N_REAL; i++) {
        const MDReal *v = &MD_REAL[i];
        double x = in->s.real[i];
        char xs[NUM_LEN], ls[NUM_LEN];
        int ok;
        if (v->causality != MD_PARAMETER) {
            continue;
        }
        ok = isfinite(x) && (!v->has_lower || (v->lower_strict ? x > v->lower : x >= v->lower));
        format_double(x, xs);
        if (!ok) {
            format_double(v->lower, ls);
            LOG_ERROR(in, "plant parameter %s = %s is invalid; expected a finite number %s %s", v->name, xs,
                      v->lower_strict ? ">" : ">=", ls);
            bad = 1;
        } else if (v->baked && x != v->start) {
            format_double(v->start, ls);
            LOG_ERROR(in,
                      "plant parameter %s = %s differs from %s, the value baked into this FMU's linear "
                      "model; regenerate the FMU with: ffc export-fmu MODEL.json --plant-param %s=%s",
                      v->name, xs, ls, v->name, xs);
            bad = 1;
        }
    }
    for (i = 0; i < MD_N_INTEGER; i++) {
        const MDInteger *v = &MD_INTEGER[i];
        if (in->s.integer[i] < v->lower) {
            LOG_ERROR(in, "plant parameter %s = %d is invalid; expected an integer >= %d", v->name,
                      in->s.integer[i], v->lower);
            bad = 1;
        }
    }
    return bad;
}

static void collect_parameters(const Instance *in, PlantParameters *p)
{
    const double *r = in->s.real;
    const int *k = in->s.integer;
    memset(p, 0, sizeof *p);
#define REAL_PARAMETER(name) p->name = r[MD_VR_##name];
#define INTEGER_PARAMETER(name) p->name = (unsigned long long)k[MD_VR_##name - MD_N_REAL];
    PLANT_REAL_PARAMETERS(REAL_PARAMETER)
    PLANT_INTEGER_PARAMETERS(INTEGER_PARAMETER)
#undef REAL_PARAMETER
#undef INTEGER_PARAMETER
}

/* ------------------------------------------------------------------ inquiry */
const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    CHECK(c, "fmi2SetDebugLogging", ANY_PHASE)
    return fmu2_set_debug_logging(&in->log, loggingOn, nCategories, categories);
}

/* ------------------------------------------------------------------ life cycle */
fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Instance *in;
    const char *name = (instanceName != NULL && instanceName[0] != '\0') ? instanceName : MD_MODEL_IDENTIFIER;
    size_t len;
    int k;
    (void)fmuResourceLocation; /* the model is compiled in: no resources are read */
    (void)visible;
    if (functions == NULL) {
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        fmu2_early_error(functions, name, "fmi2Instantiate: " MD_MODEL_IDENTIFIER " is a co-simulation FMU only");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MD_GUID) != 0) {
        fmu2_early_error(functions, name, "fmi2Instantiate: the GUID does not match this binary's (" MD_GUID
                                          "); the binary and modelDescription.xml come from different builds");
        return NULL;
    }
    in = functions->allocateMemory ? (Instance *)functions->allocateMemory(1, sizeof(Instance))
                                   : (Instance *)calloc(1, sizeof(Instance));
    if (in == NULL) {
        return NULL;
    }
    in->log.logger = functions->logger;
    in->log.environment = functions->componentEnvironment;
    in->alloc.allocate = functions->allocateMemory ? functions->allocateMemory : calloc;
    in->alloc.release = functions->freeMemory ? functions->freeMemory : free;
    len = strlen(name);
    in->log.name = (char *)in->alloc.allocate(len + 1, 1);
    if (in->log.name == NULL) {
        in->alloc.release(in);
        return NULL;
    }
    memcpy(in->log.name, name, len + 1);
    for (k = 0; k < N_CATEGORIES; k++) {
        in->log.on[k] = loggingOn != fmi2False;
    }
    if (plant_state_init(&in->s.st, PLANT_N, &in->alloc) != PLANT_OK) {
        in->alloc.release(in->log.name);
        in->alloc.release(in);
        return NULL;
    }
    if (plant_cache_init(&in->cache, PLANT_N, &in->alloc) != PLANT_OK) {
        plant_state_release(&in->s.st);
        in->alloc.release(in->log.name);
        in->alloc.release(in);
        return NULL;
    }
    start_over(in);
    return in;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *in = (Instance *)c;
    void (*release)(void *);
    if (in == NULL) {
        return;
    }
    release = in->alloc.release;
    drop_model(in);
    plant_cache_release(&in->cache);
    plant_state_release(&in->s.st);
    release(in->log.name);
    release(in);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    CHECK(c, "fmi2SetupExperiment", IN(PHASE_INSTANTIATED))
    (void)toleranceDefined; /* the plant is integrated exactly: no tolerance to use */
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!isfinite(startTime)) {
        LOG_ERROR(in, "fmi2SetupExperiment: startTime is not finite");
        return fmi2Error;
    }
    in->s.start_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    CHECK(c, "fmi2EnterInitializationMode", IN(PHASE_INSTANTIATED))
    in->s.phase = PHASE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    PlantParameters p;
    CHECK(c, "fmi2ExitInitializationMode", IN(PHASE_INITIALIZATION))
    if (check_parameters(in)) {
        in->s.phase = PHASE_ERROR;
        return fmi2Error;
    }
    collect_parameters(in, &p);
    in->s.params = p;
    in->s.trial = (unsigned long long)in->s.integer[MD_VR_trial - MD_N_REAL];
    if (ensure_model(in) != 0) {
        LOG_ERROR(in, "fmi2ExitInitializationMode: out of memory");
        in->s.phase = PHASE_ERROR;
        return fmi2Error;
    }
    if (plant_courant(&in->model) > 1.0) {
        char h[NUM_LEN];
        format_double(p.substep_s, h);
        LOG_ERROR(in, "substep_s = %s s is too long for the friction slope %.3g N s/m on a %.3g kg stage "
                      "(needs substep_s * slope / mass <= 1, here %.3g); shorten substep_s or widen "
                      "stick_velocity_m_s",
                  h, plant_friction_slope(&p), in->model.mass_kg, plant_courant(&in->model));
        in->s.phase = PHASE_ERROR;
        return fmi2Error;
    }
    plant_state_reset(&in->s.st);
    in->out_valid = 0;
    in->s.sample = 0;
    in->s.configured = 1;
    in->s.phase = PHASE_STEP;
    fmu2_logf(&in->log, fmi2OK, CAT_ALL, "initialized at t = %.6g s: friction %s, stage mass %.6g kg, input delay %.6g s",
                in->s.start_time, in->model.friction ? "on" : "off", in->model.mass_kg, p.input_delay_s);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    CHECK(c, "fmi2Terminate", IN(PHASE_STEP) | IN(PHASE_ERROR))
    in->s.phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    CHECK(c, "fmi2Reset", ANY_PHASE)
    start_over(in);
    return fmi2OK;
}

/* ------------------------------------------------------------------ get and set */
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    size_t i;
    CHECK(c, "fmi2GetReal", ANY_PHASE)
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= MD_N_REAL) {
            LOG_ERROR(in, "fmi2GetReal: no Real variable has value reference %u", vr[i]);
            return fmi2Error;
        }
        value[i] = real_value(in, vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    size_t i;
    CHECK(c, "fmi2SetReal", IN(PHASE_INSTANTIATED) | IN(PHASE_INITIALIZATION) | IN(PHASE_STEP))
    for (i = 0; i < nvr; i++) {
        const MDReal *v;
        if (vr[i] >= MD_N_REAL) {
            LOG_ERROR(in, "fmi2SetReal: no Real variable has value reference %u", vr[i]);
            return fmi2Error;
        }
        v = &MD_REAL[vr[i]];
        if (v->causality == MD_OUTPUT) {
            LOG_ERROR(in, "fmi2SetReal: %s is an output; it cannot be set", v->name);
            return fmi2Error;
        }
        if (v->causality == MD_PARAMETER && in->s.phase == PHASE_STEP) {
            LOG_ERROR(in, "fmi2SetReal: %s is a fixed parameter; set it before fmi2ExitInitializationMode",
                      v->name);
            return fmi2Error;
        }
        if (v->causality == MD_INPUT && !isfinite(value[i])) {
            char xs[NUM_LEN];
            format_double(value[i], xs);
            LOG_ERROR(in, "fmi2SetReal: %s = %s is not finite", v->name, xs);
            return fmi2Error;
        }
        in->s.real[vr[i]] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    size_t i;
    CHECK(c, "fmi2GetInteger", ANY_PHASE)
    for (i = 0; i < nvr; i++) {
        if (vr[i] < MD_N_REAL || vr[i] >= MD_N_REAL + MD_N_INTEGER) {
            LOG_ERROR(in, "fmi2GetInteger: no Integer variable has value reference %u", vr[i]);
            return fmi2Error;
        }
        value[i] = in->s.integer[vr[i] - MD_N_REAL];
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    size_t i;
    CHECK(c, "fmi2SetInteger", IN(PHASE_INSTANTIATED) | IN(PHASE_INITIALIZATION) | IN(PHASE_STEP))
    for (i = 0; i < nvr; i++) {
        if (vr[i] < MD_N_REAL || vr[i] >= MD_N_REAL + MD_N_INTEGER) {
            LOG_ERROR(in, "fmi2SetInteger: no Integer variable has value reference %u", vr[i]);
            return fmi2Error;
        }
        if (in->s.phase == PHASE_STEP) { /* every Integer is a fixed parameter */
            LOG_ERROR(in, "fmi2SetInteger: %s is a fixed parameter; set it before fmi2ExitInitializationMode",
                      MD_INTEGER[vr[i] - MD_N_REAL].name);
            return fmi2Error;
        }
        in->s.integer[vr[i] - MD_N_REAL] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    CHECK(c, "fmi2GetBoolean", ANY_PHASE)
    (void)value;
    if (nvr > 0) {
        LOG_ERROR(in, "fmi2GetBoolean: this FMU has no Boolean variables (value reference %u)", vr[0]);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    CHECK(c, "fmi2SetBoolean", ANY_PHASE)
    (void)value;
    if (nvr > 0) {
        LOG_ERROR(in, "fmi2SetBoolean: this FMU has no Boolean variables (value reference %u)", vr[0]);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    CHECK(c, "fmi2GetString", ANY_PHASE)
    (void)value;
    if (nvr > 0) {
        LOG_ERROR(in, "fmi2GetString: this FMU has no String variables (value reference %u)", vr[0]);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    CHECK(c, "fmi2SetString", ANY_PHASE)
    (void)value;
    if (nvr > 0) {
        LOG_ERROR(in, "fmi2SetString: this FMU has no String variables (value reference %u)", vr[0]);
        return fmi2Error;
    }
    return fmi2OK;
}

/* ------------------------------------------------------------------ FMU state */
static Snapshot *snapshot_new(const Instance *in)
{
    Snapshot *snap = (Snapshot *)in->alloc.allocate(1, sizeof(Snapshot));
    if (snap != NULL && plant_state_init(&snap->st, PLANT_N, &in->alloc) != PLANT_OK) {
        in->alloc.release(snap);
        return NULL;
    }
    if (snap != NULL) {
        snap->magic = SNAPSHOT_MAGIC;
    }
    return snap;
}

/* deep copy of src into dst; 0 on success (dst unchanged on failure) */
static int snapshot_copy(Snapshot *dst, const Snapshot *src)
{
    if (plant_state_copy(&dst->st, &src->st) != PLANT_OK) {
        return -1;
    }
    memcpy(dst, src, SNAPSHOT_HEAD);
    return 0;
}

static void snapshot_free(const Instance *in, Snapshot *snap)
{
    plant_state_release(&snap->st);
    in->alloc.release(snap);
}

static Snapshot *snapshot_checked(const Instance *in, const char *function, fmi2FMUstate state)
{
    Snapshot *snap = (Snapshot *)state;
    if (snap == NULL || snap->magic != SNAPSHOT_MAGIC) {
        LOG_ERROR(in, "%s: the FMU state is not one of this FMU's (null or overwritten)", function);
        return NULL;
    }
    return snap;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    Snapshot *snap;
    CHECK(c, "fmi2GetFMUstate", ANY_PHASE)
    if (state == NULL) {
        LOG_ERROR(in, "fmi2GetFMUstate: state is a null pointer");
        return fmi2Error;
    }
    snap = (Snapshot *)*state;
    if (snap == NULL) {
        snap = snapshot_new(in);
    } else if (snapshot_checked(in, "fmi2GetFMUstate", snap) == NULL) {
        return fmi2Error;
    }
    if (snap == NULL || snapshot_copy(snap, &in->s) != 0) {
        LOG_ERROR(in, "fmi2GetFMUstate: out of memory");
        if (snap != NULL && *state == NULL) {
            snapshot_free(in, snap);
        }
        return fmi2Error;
    }
    *state = snap;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    const Snapshot *snap;
    CHECK(c, "fmi2SetFMUstate", ANY_PHASE)
    snap = snapshot_checked(in, "fmi2SetFMUstate", state);
    if (snap == NULL) {
        return fmi2Error;
    }
    in->out_valid = 0;
    if (snapshot_copy(&in->s, snap) != 0 || (in->s.configured && ensure_model(in) != 0)) {
        LOG_ERROR(in, "fmi2SetFMUstate: out of memory");
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    Snapshot *snap;
    CHECK(c, "fmi2FreeFMUstate", ANY_PHASE)
    if (state == NULL || *state == NULL) {
        return fmi2OK;
    }
    snap = snapshot_checked(in, "fmi2FreeFMUstate", *state);
    if (snap == NULL) {
        return fmi2Error;
    }
    snap->magic = 0;
    snapshot_free(in, snap);
    *state = NULL;
    return fmi2OK;
}

/* Serialized layout (same FMU build and platform only): tag, GUID, SNAPSHOT_HEAD, the snapshot's
 * plain members, the plant's scalars, z_re and z_im (PLANT_N each), then the pending FIFO's
 * arrival times and values (n_pending each). */
#define SERIAL_FIXED (sizeof SERIAL_TAG + sizeof MD_GUID + sizeof(size_t) + SNAPSHOT_HEAD + sizeof(PlantScalars) + \
                      2 * PLANT_N * sizeof(double))
#define SERIAL_ENTRY (sizeof(long long) + sizeof(double))

static size_t serialized_size(const Snapshot *snap)
{
    return SERIAL_FIXED + (size_t)snap->st.s.n_pending * SERIAL_ENTRY;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    const Snapshot *snap;
    CHECK(c, "fmi2SerializedFMUstateSize", ANY_PHASE)
    snap = snapshot_checked(in, "fmi2SerializedFMUstateSize", state);
    if (snap == NULL || size == NULL) {
        return fmi2Error;
    }
    *size = serialized_size(snap);
    return fmi2OK;
}

/* the snapshot's FIFO as two arrays from the host's allocator (NULL, NULL when empty); 0 on success */
static int fifo_arrays(const Instance *in, long long n, long long **at, double **u)
{
    *at = NULL;
    *u = NULL;
    if (n == 0) {
        return 0;
    }
    *at = (long long *)in->alloc.allocate((size_t)n, sizeof(long long));
    *u = (double *)in->alloc.allocate((size_t)n, sizeof(double));
    if (*at == NULL || *u == NULL) {
        if (*at != NULL) {
            in->alloc.release(*at);
        }
        if (*u != NULL) {
            in->alloc.release(*u);
        }
        return -1;
    }
    return 0;
}

static void fifo_free(const Instance *in, long long *at, double *u)
{
    if (at != NULL) {
        in->alloc.release(at);
    }
    if (u != NULL) {
        in->alloc.release(u);
    }
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serializedState[], size_t size)
{
    const Snapshot *snap;
    PlantScalars sc;
    double z_re[PLANT_N], z_im[PLANT_N];
    long long *at;
    double *u;
    size_t off = 0, head = SNAPSHOT_HEAD, n;
    CHECK(c, "fmi2SerializeFMUstate", ANY_PHASE)
    snap = snapshot_checked(in, "fmi2SerializeFMUstate", state);
    if (snap == NULL) {
        return fmi2Error;
    }
    if (size < serialized_size(snap)) {
        LOG_ERROR(in, "fmi2SerializeFMUstate: buffer of %lu bytes; %lu needed", (unsigned long)size,
                  (unsigned long)serialized_size(snap));
        return fmi2Error;
    }
    n = (size_t)snap->st.s.n_pending;
    if (fifo_arrays(in, (long long)n, &at, &u) != 0) {
        LOG_ERROR(in, "fmi2SerializeFMUstate: out of memory");
        return fmi2Error;
    }
    plant_state_get(&snap->st, &sc, z_re, z_im, at, u);
    memcpy(serializedState + off, SERIAL_TAG, sizeof SERIAL_TAG);
    off += sizeof SERIAL_TAG;
    memcpy(serializedState + off, MD_GUID, sizeof MD_GUID);
    off += sizeof MD_GUID;
    memcpy(serializedState + off, &head, sizeof head);
    off += sizeof head;
    memcpy(serializedState + off, snap, SNAPSHOT_HEAD);
    off += SNAPSHOT_HEAD;
    memcpy(serializedState + off, &sc, sizeof sc);
    off += sizeof sc;
    memcpy(serializedState + off, z_re, sizeof z_re);
    off += sizeof z_re;
    memcpy(serializedState + off, z_im, sizeof z_im);
    off += sizeof z_im;
    if (n > 0) {
        memcpy(serializedState + off, at, n * sizeof(long long));
        off += n * sizeof(long long);
        memcpy(serializedState + off, u, n * sizeof(double));
    }
    fifo_free(in, at, u);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *state)
{
    Snapshot *snap;
    unsigned magic;
    PlantScalars sc;
    double z_re[PLANT_N], z_im[PLANT_N];
    long long *at;
    double *u;
    size_t off, head = 0, n;
    int fresh;
    CHECK(c, "fmi2DeSerializeFMUstate", ANY_PHASE)
    if (state == NULL || serializedState == NULL || size < SERIAL_FIXED ||
        memcmp(serializedState, SERIAL_TAG, sizeof SERIAL_TAG) != 0 ||
        memcmp(serializedState + sizeof SERIAL_TAG, MD_GUID, sizeof MD_GUID) != 0) {
        LOG_ERROR(in, "fmi2DeSerializeFMUstate: the bytes are not a state serialized by this FMU build");
        return fmi2Error;
    }
    off = sizeof SERIAL_TAG + sizeof MD_GUID;
    memcpy(&head, serializedState + off, sizeof head);
    off += sizeof head;
    if (head != SNAPSHOT_HEAD) {
        LOG_ERROR(in, "fmi2DeSerializeFMUstate: the state was serialized on another platform");
        return fmi2Error;
    }
    memcpy(&magic, serializedState + off, sizeof magic);
    memcpy(&sc, serializedState + off + SNAPSHOT_HEAD, sizeof sc);
    if (magic != SNAPSHOT_MAGIC || sc.n_pending < 0 ||
        size != SERIAL_FIXED + (size_t)sc.n_pending * SERIAL_ENTRY) {
        LOG_ERROR(in, "fmi2DeSerializeFMUstate: %lu bytes do not hold a complete state", (unsigned long)size);
        return fmi2Error;
    }
    if (*state != NULL && snapshot_checked(in, "fmi2DeSerializeFMUstate", *state) == NULL) {
        return fmi2Error;
    }
    n = (size_t)sc.n_pending;
    fresh = *state == NULL;
    snap = fresh ? snapshot_new(in) : (Snapshot *)*state;
    if (snap == NULL || fifo_arrays(in, (long long)n, &at, &u) != 0) {
        LOG_ERROR(in, "fmi2DeSerializeFMUstate: out of memory");
        if (snap != NULL && fresh) {
            snapshot_free(in, snap);
        }
        return fmi2Error;
    }
    off += SNAPSHOT_HEAD + sizeof sc;
    memcpy(z_re, serializedState + off, sizeof z_re);
    off += sizeof z_re;
    memcpy(z_im, serializedState + off, sizeof z_im);
    off += sizeof z_im;
    if (n > 0) {
        memcpy(at, serializedState + off, n * sizeof(long long));
        off += n * sizeof(long long);
        memcpy(u, serializedState + off, n * sizeof(double));
    }
    if (plant_state_set(&snap->st, &sc, z_re, z_im, at, u) != PLANT_OK) {
        LOG_ERROR(in, "fmi2DeSerializeFMUstate: out of memory");
        fifo_free(in, at, u);
        if (fresh) {
            snapshot_free(in, snap);
        }
        return fmi2Error;
    }
    fifo_free(in, at, u);
    memcpy(snap, serializedState + sizeof SERIAL_TAG + sizeof MD_GUID + sizeof head, SNAPSHOT_HEAD);
    *state = snap;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    CHECK(c, "fmi2GetDirectionalDerivative", ANY_PHASE)
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    LOG_ERROR(in, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative=false)");
    return fmi2Error;
}

/* ------------------------------------------------------------------ co-simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    CHECK(c, "fmi2SetRealInputDerivatives", ANY_PHASE)
    (void)vr, (void)order, (void)value;
    if (nvr == 0) {
        return fmi2OK;
    }
    LOG_ERROR(in, "fmi2SetRealInputDerivatives: the command is held over each step (canInterpolateInputs=false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    CHECK(c, "fmi2GetRealOutputDerivatives", ANY_PHASE)
    (void)vr, (void)order, (void)value;
    if (nvr == 0) {
        return fmi2OK;
    }
    LOG_ERROR(in, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    char a[NUM_LEN], b[NUM_LEN];
    double now, tol, quanta;
    long long d;
    int rc;
    CHECK(c, "fmi2DoStep", IN(PHASE_STEP))
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!(communicationStepSize > 0) || !isfinite(communicationStepSize)) {
        format_double(communicationStepSize, a);
        LOG_ERROR(in, "fmi2DoStep: communicationStepSize = %s s; expected a positive finite number", a);
        return fmi2Error;
    }
    now = in->s.start_time + (double)in->s.st.s.n * in->model.quantum;
    tol = 1e-6 * communicationStepSize + 1e-9 * fabs(now);
    if (!(fabs(currentCommunicationPoint - now) <= tol)) {
        format_double(currentCommunicationPoint, a);
        format_double(now, b);
        LOG_ERROR(in, "fmi2DoStep: currentCommunicationPoint = %s s, but this instance is at t = %s s; it "
                      "steps on from its current time only (restore an earlier state with fmi2SetFMUstate)",
                  a, b);
        return fmi2Error;
    }
    quanta = communicationStepSize / in->model.quantum; /* checked before llrint can overflow */
    d = quanta < 4.0e18 ? plant_quanta(&in->model, communicationStepSize) : -1;
    if (d == 0) {
        format_double(communicationStepSize, a);
        format_double(in->model.quantum, b);
        LOG_ERROR(in, "fmi2DoStep: communicationStepSize = %s s is shorter than the plant's time quantum %s s "
                      "(substep_s / 2^30)", a, b);
        return fmi2Error;
    }
    rc = PLANT_RANGE;
    if (d > 0) { /* plant_step leaves the outputs of the state it leaves, whatever it returns */
        rc = plant_step(&in->model, &in->s.st, &in->cache, in->s.real[MD_VR_command_m], d, in->out);
        in->out_valid = 1;
    }
    if (rc != PLANT_OK) {
        format_double(currentCommunicationPoint, a);
        format_double((double)in->s.st.s.n * in->model.quantum, b);
        if (rc == PLANT_NONFINITE) {
            LOG_ERROR(in, "fmi2DoStep at t = %s s: the plant state became non-finite at t = %s s", a, b);
        } else if (rc == PLANT_OUTPUT) { /* PlantState.advance's words */
            char y[NUM_LEN], v[NUM_LEN], u[NUM_LEN];
            format_double(in->out[0], y);
            format_double(in->out[1], v);
            format_double(in->s.real[MD_VR_command_m], u);
            LOG_ERROR(in, "fmi2DoStep at t = %s s: the plant's output became non-finite (position %s, velocity %s) "
                          "at t = %s s while its state stayed finite: the command %s m is beyond what this model's "
                          "output can represent", a, y, v, b, u);
        } else if (rc == PLANT_RANGE) { /* refused before anything changed: no error state */
            LOG_ERROR(in, "fmi2DoStep at t = %s s: the step would take the plant's clock past its range "
                          "(2^62 quanta of substep_s / 2^30); split the run or lengthen substep_s", a);
            return fmi2Error;
        } else {
            LOG_ERROR(in, "fmi2DoStep at t = %s s: out of memory for the input delay queue", a);
        }
        in->s.phase = PHASE_ERROR;
        return fmi2Error;
    }
    in->s.sample++;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    CHECK(c, "fmi2CancelStep", ANY_PHASE)
    LOG_ERROR(in, "fmi2CancelStep: fmi2DoStep always completes before it returns; there is nothing to cancel");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    CHECK(c, "fmi2GetStatus", ANY_PHASE)
    (void)s, (void)value;
    return fmi2Discard; /* only meaningful after fmi2Pending, which this FMU never returns */
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    CHECK(c, "fmi2GetRealStatus", ANY_PHASE)
    if (s == fmi2LastSuccessfulTime && value != NULL) {
        *value = in->s.start_time + (in->model_ready ? (double)in->s.st.s.n * in->model.quantum : 0.0);
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    CHECK(c, "fmi2GetIntegerStatus", ANY_PHASE)
    (void)s, (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    CHECK(c, "fmi2GetBooleanStatus", ANY_PHASE)
    if (s == fmi2Terminated && value != NULL) {
        *value = fmi2False; /* the plant never asks to stop */
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    CHECK(c, "fmi2GetStringStatus", ANY_PHASE)
    (void)s, (void)value;
    return fmi2Discard;
}

/*
 * ilc_controller.c -- the native ILC controller, independent of the FMI version; see ilc_controller.h.
 *
 * The numbers (the model's second-order sections, y*, the initial command, the trial grid, the
 * hold-from sample, the safe step, the session's fingerprint) are generated into controller_data.h
 * by ffc.native.controller from the very ffcore.session.LearningSession the Python controller would
 * build with the same parameters.
 */
#include "ilc_controller.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "controller_data.h"
#include "ilc_basis.h"
#include "ilc_core.h"
#include "ilc_state.h"
#include "ilc_writer.h"

#define SNAPSHOT_MAGIC 0x46464349u /* "FFCI" */
static const char SERIAL_TAG[8] = {'F', 'F', 'C', 'I', 'L', 'C', '0', '1'};
#define MSG_LEN 2048

enum { LAW_GRADIENT = 0, LAW_NORM_OPTIMAL = 1, LAW_BASIS = 2 };
static const char *const LAW_NAMES[] = {"gradient", "norm-optimal", "basis"};
#define NAME_LEN 40 /* a basis function's name */

/* everything an FMU state saves */
typedef struct {
    double real[CTL_N_VARIABLES];
    int integer[CTL_N_VARIABLES];
    char *string[CTL_N_VARIABLES];
    int initialized;
    double start_time;
    long long k;     /* samples recorded in this run */
    int done;        /* the trial's end was processed */
    long long trial; /* the trial being played */
    CtlSummary *history;
    size_t n_history, cap_history;
    double command[CTL_N];
    double y[CTL_N];
    size_t n_theta;                 /* the basis law's coefficients of `command` (0 for the other laws) */
    double theta[CTL_MAX_BASIS];
} Values;

struct CtlSnapshot {
    unsigned magic;
    int phase;
    Values v;
};

struct Controller {
    JsonAllocator alloc;
    CtlLog log;
    void *env;
    Values v;
    CtlWriter *writer;      /* writes the learning-state file off the calling thread (ilc_writer.h) */
    long long written_trial; /* the trial whose end the writer's last state is (for its error message) */
    /* derived from the parameters at initialization */
    JsonValue fingerprint;
    int law;
    double alpha, weight;
    IlcFilter filter;
    IlcHold hold;
    /* the basis law (update_law = basis): its functions and factorization, built by configure() */
    IlcBasisSpec basis;
    int estimator;                  /* 0: ls, 1: iv */
    IlcBasisSolver solver;
    double *phi, *basis_work, dtheta[CTL_MAX_BASIS];
    int kinds[CTL_MAX_BASIS], penalised[CTL_MAX_BASIS];
    size_t ipiv[CTL_MAX_BASIS];
    char names[CTL_MAX_BASIS][NAME_LEN];
    /* work space of the trial's end */
    double e[CTL_N], du[CTL_N], next[CTL_N], lq_work[ILC_NORM_OPTIMAL_UPDATE_WORK(CTL_LQ_NX_ALLOC)];
    /* the norm-optimal law's Riccati gains (ilc_norm_optimal_gains), for the weight lq_weight (0: none yet) */
    IlcLqModel lq;
    double lq_weight, lq_k[CTL_N * CTL_LQ_NX_ALLOC], lq_rinv[CTL_N];
    double lq_scratch[6 * (CTL_LQ_NX + 1) * (CTL_LQ_NX + 1) + 4 * (CTL_LQ_NX + 1)];
    double dtail[CTL_N], gtail[CTL_N]; /* the final-value change and its predicted effect G dtail */
};

/* ------------------------------------------------------------------ table access */
const char *ctl_guid(void) { return CTL_GUID; }
const char *ctl_model_identifier(void) { return CTL_MODEL_IDENTIFIER; }
size_t ctl_variable_count(void) { return CTL_N_VARIABLES; }
double ctl_sample_period(void) { return CTL_SAMPLE_PERIOD; }

const CtlVariable *ctl_variable(size_t vr)
{
    return vr < CTL_N_VARIABLES ? &CTL_VARIABLES[vr] : NULL;
}

/* ------------------------------------------------------------------ messages */
static void say(const Controller *c, int status, const char *fmt, ...)
{
    char msg[MSG_LEN];
    size_t n;
    va_list ap;
    if (c->log == NULL) {
        return;
    }
    n = (size_t)snprintf(msg, sizeof msg, "%s: ", CTL_MODEL_IDENTIFIER);
    va_start(ap, fmt);
    vsnprintf(msg + n, sizeof msg - n, fmt, ap);
    va_end(ap);
    c->log(c->env, status, msg);
}

#define ERROR(c, ...) say((c), 3, __VA_ARGS__)

static void fmt(double x, char buf[JSON_NUM_LEN])
{
    if (isfinite(x)) {
        json_format_number(x, buf);
    } else {
        snprintf(buf, JSON_NUM_LEN, "%s", isnan(x) ? "nan" : x > 0 ? "inf" : "-inf");
    }
}

/* ------------------------------------------------------------------ values */
static char *copy_string(const JsonAllocator *a, const char *s)
{
    size_t len = strlen(s);
    char *out = (char *)a->allocate(len + 1, 1);
    if (out != NULL) {
        memcpy(out, s, len + 1);
    }
    return out;
}

static void values_release(const JsonAllocator *a, Values *v)
{
    size_t i;
    for (i = 0; i < CTL_N_VARIABLES; i++) {
        if (v->string[i] != NULL) {
            a->release(v->string[i]);
            v->string[i] = NULL;
        }
    }
    if (v->history != NULL) {
        a->release(v->history);
    }
    v->history = NULL;
    v->n_history = v->cap_history = 0;
}

/* dst = src, deep (dst's strings and history released); the history gets room for one more trial */
static int values_copy(const JsonAllocator *a, Values *dst, const Values *src)
{
    char *strings[CTL_N_VARIABLES];
    CtlSummary *history;
    size_t i;
    memset(strings, 0, sizeof strings);
    history = (CtlSummary *)a->allocate(src->n_history + 1, sizeof(CtlSummary));
    for (i = 0; i < CTL_N_VARIABLES && history != NULL; i++) {
        if (src->string[i] != NULL && (strings[i] = copy_string(a, src->string[i])) == NULL) {
            break;
        }
    }
    if (history == NULL || i < CTL_N_VARIABLES) {
        for (i = 0; i < CTL_N_VARIABLES; i++) {
            if (strings[i]) a->release(strings[i]);
        }
        if (history) a->release(history);
        return -1;
    }
    if (src->n_history > 0) {
        memcpy(history, src->history, src->n_history * sizeof(CtlSummary));
    }
    values_release(a, dst);
    memcpy(dst, src, sizeof *dst);
    memcpy(dst->string, strings, sizeof strings);
    dst->history = history;
    dst->cap_history = src->n_history + 1;
    return 0;
}

static int load_start_values(Controller *c)
{
    size_t i;
    values_release(&c->alloc, &c->v);
    memset(&c->v, 0, sizeof c->v);
    for (i = 0; i < CTL_N_VARIABLES; i++) {
        const CtlVariable *v = &CTL_VARIABLES[i];
        c->v.real[i] = v->real_start;
        c->v.integer[i] = v->integer_start;
        if (v->type == CTL_STRING && (c->v.string[i] = copy_string(&c->alloc, v->string_start)) == NULL) {
            return -1;
        }
    }
    memcpy(c->v.command, CTL_INITIAL_COMMAND, sizeof c->v.command);
    return 0;
}

double ctl_get_real(const Controller *c, size_t vr) { return c->v.real[vr]; }
int ctl_get_integer(const Controller *c, size_t vr) { return c->v.integer[vr]; }
const char *ctl_get_string(const Controller *c, size_t vr) { return c->v.string[vr] ? c->v.string[vr] : ""; }
void ctl_set_real(Controller *c, size_t vr, double x) { c->v.real[vr] = x; }
void ctl_set_integer(Controller *c, size_t vr, int x) { c->v.integer[vr] = x; }

int ctl_set_string(Controller *c, size_t vr, const char *s)
{
    char *copy;
    ctl_writer_wait(c->writer); /* the writer borrows the path */
    copy = copy_string(&c->alloc, s ? s : "");
    if (copy == NULL) {
        return -1;
    }
    if (c->v.string[vr] != NULL) {
        c->alloc.release(c->v.string[vr]);
    }
    c->v.string[vr] = copy;
    return 0;
}

void ctl_get_values(const Controller *c, CtlType type, const unsigned int vr[], size_t n, void *values)
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (type == CTL_REAL) {
            ((double *)values)[i] = ctl_get_real(c, vr[i]);
        } else if (type == CTL_INTEGER) {
            ((int *)values)[i] = ctl_get_integer(c, vr[i]);
        } else {
            ((const char **)values)[i] = ctl_get_string(c, vr[i]);
        }
    }
}

int ctl_set_values(Controller *c, CtlType type, const unsigned int vr[], size_t n, const void *values)
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (type == CTL_REAL) {
            ctl_set_real(c, vr[i], ((const double *)values)[i]);
        } else if (type == CTL_INTEGER) {
            ctl_set_integer(c, vr[i], ((const int *)values)[i]);
        } else if (ctl_set_string(c, vr[i], ((const char *const *)values)[i]) != 0) {
            return -1;
        }
    }
    return 0;
}

double ctl_time(const Controller *c)
{
    return c->v.start_time + (double)c->v.k * CTL_SAMPLE_PERIOD;
}

/* ------------------------------------------------------------------ the basis law's arrays */
static void basis_release(Controller *c)
{
    double **arrays[] = {&c->phi, &c->basis_work, &c->solver.z, &c->solver.scale, &c->solver.qr, &c->solver.tau};
    size_t i;
    for (i = 0; i < sizeof arrays / sizeof arrays[0]; i++) {
        if (*arrays[i] != NULL) {
            c->alloc.release(*arrays[i]);
            *arrays[i] = NULL;
        }
    }
    c->solver.p = 0;
}

/* ------------------------------------------------------------------ the state file's writer */
/* Report a failed write of the learning-state file (block: wait for a write in flight first): -1 (logged)
 * when one failed, else 0. */
static int collect_write(Controller *c, int block)
{
    char msg[CTL_WRITER_MSG];
    if (ctl_writer_collect(c->writer, block, msg, sizeof msg) == 0) {
        return 0;
    }
    ERROR(c, "trial %lld could not be completed: %s", c->written_trial, msg);
    return -1;
}

/* ------------------------------------------------------------------ life cycle */
Controller *ctl_create(const JsonAllocator *a, CtlLog log, void *env)
{
    char msg[512];
    Controller *c = (Controller *)a->allocate(1, sizeof(Controller));
    if (c == NULL) {
        return NULL;
    }
    c->alloc = *a;
    c->log = log;
    c->env = env;
    if (json_parse(CTL_FINGERPRINT_JSON, sizeof CTL_FINGERPRINT_JSON - 1, a, &c->fingerprint, msg, sizeof msg) != 0 ||
        load_start_values(c) != 0 || (c->writer = ctl_writer_create(a, CTL_N, CTL_MAX_BASIS)) == NULL) {
        ERROR(c, "out of memory at instantiation");
        ctl_destroy(c);
        return NULL;
    }
    c->filter.n_sections = CTL_N_SECTIONS;
    c->filter.sos = CTL_SOS;
    c->filter.gain = CTL_GAIN;
    c->filter.shift = CTL_SHIFT;
    c->hold = CTL_FINAL_FIXED ? ilc_hold_fixed(CTL_N, CTL_HOLD_FROM) : ilc_hold(CTL_N, CTL_HOLD_FROM);
    c->lq.nx = CTL_LQ_NX;
    c->lq.diag = CTL_LQ_DIAG;
    c->lq.upper = CTL_LQ_UPPER;
    c->lq.lower = CTL_LQ_LOWER;
    c->lq.nnz = CTL_LQ_NNZ;
    c->lq.rows = CTL_LQ_ROWS;
    c->lq.cols = CTL_LQ_COLS;
    c->lq.values = CTL_LQ_VALUES;
    c->lq.b = CTL_LQ_B;
    c->lq.c = CTL_LQ_C;
    c->lq.d = CTL_LQ_D;
    c->lq_weight = 0.0;
    return c;
}

void ctl_destroy(Controller *c)
{
    void (*release)(void *);
    if (c == NULL) {
        return;
    }
    release = c->alloc.release;
    if (c->writer != NULL) {
        collect_write(c, 1); /* a host that exits after fmi2FreeInstance keeps the file */
        ctl_writer_destroy(c->writer);
    }
    basis_release(c);
    values_release(&c->alloc, &c->v);
    json_free(&c->fingerprint, &c->alloc);
    release(c);
}

int ctl_reset(Controller *c)
{
    int rc = collect_write(c, 1);
    if (load_start_values(c) != 0) {
        ERROR(c, "out of memory resetting the instance");
        rc = -1;
    }
    return rc;
}

/* ------------------------------------------------------------------ parameters */
static int check_baked(const Controller *c, size_t vr)
{
    const CtlVariable *v = &CTL_VARIABLES[vr];
    char have[JSON_NUM_LEN + 256], want[JSON_NUM_LEN + 256], flag_value[JSON_NUM_LEN + 256];
    if (v->type == CTL_REAL) {
        double x = c->v.real[vr];
        if (x == v->real_start) return 0;
        fmt(x, have);
        fmt(v->real_start, want);
        if (v->flag_reciprocal) { /* a rate for the command line: 12 digits show 1/2e-05 as 50000 */
            snprintf(flag_value, sizeof flag_value, "%.12g", 1.0 / x);
        } else {
            fmt(x, flag_value);
        }
    } else if (v->type == CTL_INTEGER) {
        if (c->v.integer[vr] == v->integer_start) return 0;
        snprintf(have, sizeof have, "%d", c->v.integer[vr]);
        snprintf(want, sizeof want, "%d", v->integer_start);
        snprintf(flag_value, sizeof flag_value, "%d", c->v.integer[vr]);
    } else {
        const char *s = ctl_get_string(c, vr);
        if (strcmp(s, v->string_start) == 0) return 0;
        snprintf(have, sizeof have, "'%.200s'", s);
        snprintf(want, sizeof want, "'%.200s'", v->string_start);
        snprintf(flag_value, sizeof flag_value, "%.200s", s);
    }
    ERROR(c, "%s = %s differs from %s, the value this FMU was generated for (the design and the learning "
             "reference are computed at generation); regenerate it with: ffc export-fmu --controller %s %s "
             "(and the other options it was generated with)", v->name, have, want, v->flag, flag_value);
    return 1;
}

/* 0 when the file holds exactly the bytes of the model file this FMU was generated from */
static int check_model_file(const Controller *c, const char *path)
{
    FILE *f = fopen(path, "rb");
    unsigned char buf[4096];
    size_t got, at = 0;
    int same = 1;
    if (f == NULL) {
        ERROR(c, "model_file = '%s' cannot be read: %s", path, strerror(errno));
        return 1;
    }
    while (same && (got = fread(buf, 1, sizeof buf, f)) > 0) {
        same = at + got <= CTL_MODEL_FILE_SIZE && memcmp(buf, CTL_MODEL_FILE + at, got) == 0;
        at += got;
    }
    fclose(f);
    if (same && at == CTL_MODEL_FILE_SIZE) {
        return 0;
    }
    ERROR(c, "model_file = '%s' is not the model file this FMU was generated from (model '%s', %lu bytes, shipped "
             "as resources/model.json): the native controller's model, design and reference are compiled in; "
             "generate one for this model with: ffc export-fmu --controller --model %s", path, CTL_MODEL_NAME,
          (unsigned long)CTL_MODEL_FILE_SIZE, path);
    return 1;
}

/* The families of the basis parameter (comma-separated, spaces around names ignored, as
 * ffcore.basis.BasisSpec.parse): the ILC_BASIS_* bits, or 0 with the problem logged. */
static unsigned parse_families(const Controller *c, const char *text)
{
    static const char *const NAMES[] = {"derivatives", "fir", "command-fir"};
    static const unsigned BITS[] = {ILC_BASIS_DERIVATIVES, ILC_BASIS_FIR, ILC_BASIS_COMMAND_FIR};
    unsigned families = 0;
    const char *p = text;
    while (*p != '\0') {
        const char *start, *end;
        size_t len, k;
        while (*p == ' ' || *p == '\t') p++;
        start = p;
        while (*p != '\0' && *p != ',') p++;
        end = p;
        while (end > start && (end[-1] == ' ' || end[-1] == '\t')) end--;
        len = (size_t)(end - start);
        if (*p == ',') p++;
        if (len == 0) continue;
        for (k = 0; k < 3 && !(strlen(NAMES[k]) == len && strncmp(start, NAMES[k], len) == 0); k++) {
        }
        if (k == 3) {
            ERROR(c, "basis family '%.*s' is unknown; expected some of ('derivatives', 'fir', 'command-fir')",
                  (int)(len < 200 ? len : 200), start);
            return 0;
        }
        if (families & BITS[k]) {
            ERROR(c, "basis = '%.200s' names the family %s twice", text, NAMES[k]);
            return 0;
        }
        families |= BITS[k];
    }
    if (families == 0) {
        ERROR(c, "basis = '%.200s': the basis needs at least one family; expected some of ('derivatives', 'fir', "
                 "'command-fir')", text);
    }
    return families;
}

/* the basis parameters (checked whatever the law, as SessionConfig checks them); the number of problems */
static int check_basis(const Controller *c, int is_law)
{
    int bad = 0, taps = c->v.integer[CTL_VR_basis_taps], preview = c->v.integer[CTL_VR_basis_preview];
    double w = c->v.real[CTL_VR_basis_weight];
    const char *est = ctl_get_string(c, CTL_VR_basis_estimator);
    char xs[JSON_NUM_LEN];
    unsigned families = parse_families(c, ctl_get_string(c, CTL_VR_basis));
    if (families == 0) {
        bad++;
    }
    if (taps < 1) {
        ERROR(c, "basis_taps = %d is invalid; expected an integer >= 1", taps);
        bad++;
    } else if (preview < -1 || preview >= taps) {
        ERROR(c, "basis_preview = %d is invalid; expected -1 ((basis_taps - 1) / 2) or an integer in 0..%d", preview,
              taps - 1);
        bad++;
    }
    if (strcmp(est, "ls") != 0 && strcmp(est, "iv") != 0) {
        ERROR(c, "basis_estimator = '%.200s' is unknown; expected 'ls' or 'iv'", est);
        bad++;
    }
    if (!(isfinite(w) && w >= 0)) {
        fmt(w, xs);
        ERROR(c, "basis_weight = %s is invalid; expected a finite number >= 0", xs);
        bad++;
    }
    if (is_law && bad == 0) {
        IlcBasisSpec spec;
        size_t p;
        spec.families = families;
        spec.taps = taps;
        spec.n_lowpass = CTL_N_LOWPASS;
        p = ilc_basis_size(&spec);
        if ((families & (ILC_BASIS_FIR | ILC_BASIS_COMMAND_FIR)) && (size_t)taps > CTL_N) {
            ERROR(c, "taps = %d is more than the %d samples of the trial; at most %d", taps, CTL_N, CTL_N);
            bad++;
        } else if (p > CTL_MAX_BASIS) {
            ERROR(c, "the basis has %lu functions; the native controller holds at most %d (fewer basis_taps)",
                  (unsigned long)p, CTL_MAX_BASIS);
            bad++;
        }
    }
    return bad;
}

/* every problem is logged; the number of problems */
static int check_parameters(const Controller *c)
{
    size_t vr;
    int bad = 0;
    char xs[JSON_NUM_LEN];
    double alpha = c->v.real[CTL_VR_ilc_alpha], weight = c->v.real[CTL_VR_ilc_weight];
    const char *law = ctl_get_string(c, CTL_VR_update_law), *model = ctl_get_string(c, CTL_VR_model_file);
    for (vr = 0; vr < CTL_N_VARIABLES; vr++) {
        if (CTL_VARIABLES[vr].causality == CTL_PARAMETER && CTL_VARIABLES[vr].baked) {
            bad += check_baked(c, vr);
        }
    }
    if (!(isfinite(alpha) && alpha >= 0)) {
        fmt(alpha, xs);
        ERROR(c, "ilc_alpha = %s is invalid; expected a finite number >= 0 (0 = the safe step 2/(G(1)^2 + "
                 "||G||inf^2))", xs);
        bad++;
    }
    if (!(isfinite(weight) && weight > 0)) {
        fmt(weight, xs);
        ERROR(c, "ilc_weight = %s is invalid; expected a positive finite number", xs);
        bad++;
    }
    if (strcmp(law, "gradient") != 0 && strcmp(law, "norm-optimal") != 0 && strcmp(law, "basis") != 0) {
        ERROR(c, "update_law = '%.200s' is unknown; expected 'gradient' (Algorithm 1), 'norm-optimal' or 'basis'",
              law);
        bad++;
    }
    bad += check_basis(c, strcmp(law, "basis") == 0);
    if (model[0] != '\0') {
        bad += check_model_file(c, model);
    }
    return bad;
}

static void set_integer(JsonValue *v, int x)
{
    json_set_number(v, (double)x);
    v->integral = 1;
}

/* "a, b, c" of the functions whose flag is set, into buf */
static void name_list(const Controller *c, const int *flag, char *buf, size_t len)
{
    size_t j, used = 0;
    buf[0] = '\0';
    for (j = 0; j < c->solver.p && used + 1 < len; j++) {
        if (flag[j]) {
            snprintf(buf + used, len - used, "%s%s", used ? ", " : "", c->names[j]);
            used = strlen(buf);
        }
    }
}

/* the functions' names, as ffcore.basis.BasisSpec.names (the Coulomb terms' generated in controller_data.h) */
static void basis_names(Controller *c)
{
    static const char *const DERIVATIVES[] = {"position", "velocity", "acceleration", "jerk", "snap", "coulomb"};
    size_t j = 0, k;
    int t;
    if (c->basis.families & ILC_BASIS_DERIVATIVES) {
        for (k = 0; k < 6; k++) snprintf(c->names[j++], NAME_LEN, "%s", DERIVATIVES[k]);
        for (k = 0; k < CTL_N_LOWPASS; k++) snprintf(c->names[j++], NAME_LEN, "%s", CTL_LOWPASS_NAMES[k]);
    }
    if (c->basis.families & ILC_BASIS_FIR) {
        for (t = 0; t < c->basis.taps; t++) snprintf(c->names[j++], NAME_LEN, "fir[%+d]", c->basis.preview - t);
    }
    if (c->basis.families & ILC_BASIS_COMMAND_FIR) {
        for (t = 0; t < c->basis.taps; t++) {
            snprintf(c->names[j++], NAME_LEN, "command-fir[%+d]", c->basis.preview - t);
        }
    }
}

/* The basis law's functions on the trial and their factorization (ffcore.basis_ilc.BasisSolver); the
 * refusals worded as ffcore words them. -1 when refused or out of memory (logged). */
static int build_basis(Controller *c)
{
    size_t n = CTL_N, p, m, q = 0, j;
    int status, preview = c->v.integer[CTL_VR_basis_preview], taps = c->v.integer[CTL_VR_basis_taps];
    double w = c->v.real[CTL_VR_basis_weight];
    char list[MSG_LEN];
    basis_release(c);
    c->basis.families = parse_families(c, ctl_get_string(c, CTL_VR_basis));
    c->basis.taps = taps;
    c->basis.preview = preview < 0 ? (taps - 1) / 2 : preview;
    c->basis.band = CTL_COULOMB_BAND_M_S;
    c->basis.n_lowpass = CTL_N_LOWPASS;
    c->basis.lp_b0 = CTL_LOWPASS_B0;
    c->basis.lp_a = CTL_LOWPASS_A;
    c->estimator = strcmp(ctl_get_string(c, CTL_VR_basis_estimator), "iv") == 0;
    p = ilc_basis_size(&c->basis);
    if (w > 0) { /* one ridge row per FIR function */
        q = (size_t)taps * (((c->basis.families & ILC_BASIS_FIR) ? 1u : 0u) +
                            ((c->basis.families & ILC_BASIS_COMMAND_FIR) ? 1u : 0u));
    }
    m = n + q;
    c->phi = (double *)c->alloc.allocate(n * p, sizeof(double));
    c->solver.z = (double *)c->alloc.allocate(n * p, sizeof(double));
    c->solver.scale = (double *)c->alloc.allocate(p, sizeof(double));
    c->solver.qr = (double *)c->alloc.allocate(m * p, sizeof(double));
    c->solver.tau = (double *)c->alloc.allocate(p, sizeof(double));
    c->basis_work = (double *)c->alloc.allocate(m * p + p * p + m + n, sizeof(double));
    c->solver.p = p;
    if (!c->phi || !c->solver.z || !c->solver.scale || !c->solver.qr || !c->solver.tau || !c->basis_work) {
        ERROR(c, "out of memory for the basis law (%lu functions on %d samples)", (unsigned long)p, CTL_N);
        basis_release(c);
        return -1;
    }
    c->basis.window = CTL_BASIS_HELD ? CTL_BASIS_WINDOW : NULL;
    ilc_basis_build(&c->basis, CTL_REFERENCE, CTL_BASIS_COMMAND, n, CTL_DT, c->phi, c->kinds, c->penalised);
    basis_names(c);
    c->solver.n = n;
    c->solver.m = m;
    c->solver.weight = w;
    c->solver.penalised = c->penalised;
    c->solver.kinds = c->kinds;
    status = ilc_basis_factor(&c->solver, &c->filter, c->phi, CTL_BASIS_RTOL);
    if (status > 0) {
        int zero[CTL_MAX_BASIS], count = 0;
        memset(zero, 0, sizeof zero);
        for (j = 0; j < p; j++) {
            zero[j] = !(c->solver.scale[j] > 0);
            count += zero[j];
        }
        name_list(c, zero, list, sizeof list);
        ERROR(c, "the basis is rank-deficient on this trial's data: %s %s zero (no model response on this trial); "
                 "remove them (command-fir needs a non-zero initial command)", list, count == 1 ? "is" : "are");
        basis_release(c);
        return -1;
    }
    if (status < 0) {
        size_t r = (size_t)(-status - 1), i;
        double coef[CTL_MAX_BASIS], big = 0.0, d = fabs(c->solver.qr[r * m + r]);
        int used[CTL_MAX_BASIS], others[CTL_MAX_BASIS], n_others = 0;
        char more[MSG_LEN];
        memset(used, 0, sizeof used);
        memset(others, 0, sizeof others);
        ilc_basis_redundancy(&c->solver, r, coef);
        for (i = 0; i < r; i++) big = fabs(coef[i]) > big ? fabs(coef[i]) : big;
        for (i = 0; i < r; i++) used[i] = big > 0 && fabs(coef[i]) >= 1e-6 * big;
        for (i = r + 1; i < p; i++) {
            others[i] = !(fabs(c->solver.qr[i * m + i]) >= CTL_BASIS_RTOL);
            n_others += others[i];
        }
        name_list(c, used, list, sizeof list);
        more[0] = '\0';
        if (n_others > 0) {
            char names[MSG_LEN / 2];
            name_list(c, others, names, sizeof names);
            snprintf(more, sizeof more, " (also redundant: %s)", names);
        }
        if (r == 0 || list[0] == '\0') {
            ERROR(c, "the basis is rank-deficient on this trial's data: %s is redundant, it is zero on this trial's "
                     "data%s; remove functions (fewer taps, other families) or give the FIR families a weight > 0",
                  c->names[r], more);
        } else {
            ERROR(c, "the basis is rank-deficient on this trial's data: %s is redundant, its model response is within "
                     "%.2g of its norm of a combination of %s%s; remove functions (fewer taps, other families) or "
                     "give the FIR families a weight > 0", c->names[r], d, list, more);
        }
        basis_release(c);
        return -1;
    }
    return 0;
}

/* the update law, its step and weight, and the fingerprint they enter; -1 when refused or out of memory */
static int configure(Controller *c)
{
    char xs[JSON_NUM_LEN];
    double alpha = c->v.real[CTL_VR_ilc_alpha];
    int preview = c->v.integer[CTL_VR_basis_preview];
    const char *law = ctl_get_string(c, CTL_VR_update_law);
    JsonValue *fa = json_get_mutable(&c->fingerprint, "alpha");
    JsonValue *fl = json_get_mutable(&c->fingerprint, "update_law");
    JsonValue *fw = json_get_mutable(&c->fingerprint, "weight");
    JsonValue *fb = json_get_mutable(&c->fingerprint, "basis");
    JsonValue *ft = json_get_mutable(&c->fingerprint, "basis_taps");
    JsonValue *fp = json_get_mutable(&c->fingerprint, "basis_preview");
    JsonValue *fe = json_get_mutable(&c->fingerprint, "basis_estimator");
    JsonValue *fbw = json_get_mutable(&c->fingerprint, "basis_weight");
    c->law = strcmp(law, "norm-optimal") == 0 ? LAW_NORM_OPTIMAL : strcmp(law, "basis") == 0 ? LAW_BASIS
                                                                                             : LAW_GRADIENT;
    c->alpha = alpha > 0 ? alpha : CTL_SAFE_ALPHA;
    c->weight = c->v.real[CTL_VR_ilc_weight];
    if (fa == NULL || fl == NULL || fw == NULL || fb == NULL || ft == NULL || fp == NULL || fe == NULL ||
        fbw == NULL) {
        ERROR(c, "the generated fingerprint lacks one of the run-time parameters' entries (a generator bug)");
        return -1;
    }
    if (alpha > 0) {
        json_set_number(fa, alpha);
    } else {
        json_set_null(fa, &c->alloc);
    }
    json_set_number(fw, c->weight);
    json_set_number(fbw, c->v.real[CTL_VR_basis_weight]);
    set_integer(ft, c->v.integer[CTL_VR_basis_taps]);
    if (preview < 0) {
        json_set_null(fp, &c->alloc);
    } else {
        set_integer(fp, preview);
    }
    if (json_set_string(fl, LAW_NAMES[c->law], &c->alloc) != 0 ||
        json_set_string(fb, ctl_get_string(c, CTL_VR_basis), &c->alloc) != 0 ||
        json_set_string(fe, ctl_get_string(c, CTL_VR_basis_estimator), &c->alloc) != 0) {
        ERROR(c, "out of memory");
        return -1;
    }
    if (c->law == LAW_BASIS) {
        return build_basis(c);
    }
    basis_release(c);
    if (c->law == LAW_NORM_OPTIMAL && c->lq_weight != c->weight) { /* the gains depend on the weight only */
        size_t bad = ilc_norm_optimal_gains(&c->lq, &c->hold, c->weight, c->lq_k, c->lq_rinv, c->lq_scratch);
        if (bad != 0) {
            fmt(c->weight, xs);
            ERROR(c, "ilc_weight = %s: the norm-optimal law's Riccati recursion lost definiteness at sample %lu "
                     "(R < weight or not finite); the model cannot be used with it", xs, (unsigned long)(bad - 1));
            c->lq_weight = 0.0;
            return -1;
        }
        c->lq_weight = c->weight;
    }
    return 0;
}

/* command = u* + Phi theta (ffcore.basis.Basis.correction) */
static void basis_command(const Controller *c, const double *theta, double *command)
{
    size_t i, j, n = CTL_N;
    for (i = 0; i < n; i++) {
        double du = 0.0;
        for (j = 0; j < c->solver.p; j++) {
            du += c->phi[j * n + i] * theta[j];
        }
        command[i] = CTL_BASIS_COMMAND[i] + du;
    }
}

static void start_outputs(Controller *c)
{
    c->v.integer[CTL_VR_trial] = (int)c->v.trial;
    c->v.integer[CTL_VR_trial_samples] = CTL_N;
    c->v.real[CTL_VR_command_m] = c->v.command[0];
    c->v.real[CTL_VR_tracking_error_m] = 0.0;
    c->v.real[CTL_VR_max_abs_error_m] = 0.0;
}

/* the file's command must be u* + Phi theta of its theta (LearningSession.open's check); 0, or -1 (logged) */
static int check_theta(Controller *c, const char *path)
{
    size_t i;
    double gap = 0.0, big = 0.0;
    basis_command(c, c->v.theta, c->next);
    for (i = 0; i < CTL_N; i++) {
        double d = fabs(c->v.command[i] - c->next[i]);
        gap = d > gap ? d : gap;
        big = fabs(c->next[i]) > big ? fabs(c->next[i]) : big;
    }
    if (gap > CTL_THETA_RTOL * (big > 1e-12 ? big : 1e-12)) {
        ERROR(c, "learning-state file '%s' does not fit this basis law: its command is %.3g m from u* + Phi theta "
              "of its theta; expected that sum to rounding (the file is corrupt, or was written from another base "
              "command u*: another design, or ffcore before the basis law's u* rested at the trial's end); start a "
              "new campaign with another learning_state_file", path, gap);
        return -1;
    }
    return 0;
}

int ctl_initialize(Controller *c, double start_time)
{
    char msg[MSG_LEN];
    const char *path = ctl_get_string(c, CTL_VR_learning_state_file);
    if (collect_write(c, 1) != 0 || check_parameters(c) > 0 || configure(c) != 0) { /* the file is read below */
        return -1;
    }
    if (c->v.history != NULL) {
        c->alloc.release(c->v.history);
    }
    c->v.history = NULL;
    c->v.n_history = c->v.cap_history = 0;
    memcpy(c->v.command, c->law == LAW_BASIS ? CTL_BASIS_COMMAND : CTL_INITIAL_COMMAND, sizeof c->v.command);
    c->v.trial = 0;
    c->v.n_theta = c->law == LAW_BASIS ? c->solver.p : 0;
    memset(c->v.theta, 0, sizeof c->v.theta);
    if (path[0] != '\0') {
        CtlStateRead st;
        int r = ctl_state_read(path, &c->fingerprint, c->v.command, CTL_N, c->v.theta, c->v.n_theta, 1, &c->alloc,
                               &st, msg, sizeof msg);
        if (r == 0 && c->v.n_theta > 0 && check_theta(c, path) != 0) {
            c->alloc.release(st.history);
            r = -2;
        }
        if (r < 0) {
            memcpy(c->v.command, c->law == LAW_BASIS ? CTL_BASIS_COMMAND : CTL_INITIAL_COMMAND, sizeof c->v.command);
            memset(c->v.theta, 0, sizeof c->v.theta);
            if (r == -1) {
                ERROR(c, "%s", msg);
            }
            return -1;
        }
        if (r == 0) {
            c->v.trial = st.trial;
            c->v.history = st.history;
            c->v.n_history = st.n_history;
            c->v.cap_history = st.cap_history;
        }
    }
    if (c->v.history == NULL) {
        c->v.history = (CtlSummary *)c->alloc.allocate(1, sizeof(CtlSummary));
        if (c->v.history == NULL) {
            ERROR(c, "out of memory");
            return -1;
        }
        c->v.cap_history = 1;
    }
    if (ctl_writer_reserve(c->writer, c->v.n_history + 1) != 0) {
        ERROR(c, "out of memory");
        return -1;
    }
    c->v.start_time = start_time;
    c->v.k = 0;
    c->v.done = 0;
    c->v.initialized = 1;
    start_outputs(c);
    say(c, 0, "trial %lld of %d samples, update law %s%s%s", c->v.trial, CTL_N, LAW_NAMES[c->law],
        path[0] ? ", learning state " : "", path);
    return 0;
}

/* ------------------------------------------------------------------ the trial */
static int finish_trial(Controller *c)
{
    char msg[MSG_LEN], bad[JSON_NUM_LEN];
    const char *path = ctl_get_string(c, CTL_VR_learning_state_file);
    size_t i = ilc_first_nonfinite(c->v.y, CTL_N);
    IlcTrialMetrics m;
    CtlSummary *s;
    double update_max = 0.0, next_theta[CTL_MAX_BASIS];
    if (i < CTL_N) {
        fmt(c->v.y[i], bad);
        ERROR(c, "trial %lld could not be completed: output has a non-finite value %s at sample %lu; the learning "
                 "state was not changed", c->v.trial, bad, (unsigned long)i);
        return -1;
    }
    m = ilc_trial_metrics(c->v.y, CTL_REFERENCE, c->e, CTL_N, CTL_TARGET_M, CTL_EPSILON_M, CTL_DT);
    if (CTL_FINAL_FIXED && c->law != LAW_BASIS) {
        /* ffcore.trial_update.CommandUpdate, final_value "model": the tail fixed at CTL_FINAL_VALUE, the samples
           before it changed by the same amount times the reference over its end value; the law learns from
           e + G dtail (not the basis law: its command is u* + Phi theta whole, its final value theta's) */
        size_t k = (size_t)CTL_HOLD_FROM;
        double end = CTL_REFERENCE[CTL_N - 1];
        double change = CTL_FINAL_VALUE - ilc_sum(c->v.command + k, CTL_N - k) / (double)(CTL_N - k);
        for (i = 0; i < k; i++) {
            c->dtail[i] = end != 0.0 ? change * (CTL_REFERENCE[i] / end) : change;
        }
        for (i = k; i < CTL_N; i++) {
            c->dtail[i] = CTL_FINAL_VALUE - c->v.command[i];
        }
        ilc_filter_apply(&c->filter, c->dtail, c->gtail, CTL_N);
        for (i = 0; i < CTL_N; i++) {
            c->e[i] += c->gtail[i];
        }
    }
    if (c->law == LAW_GRADIENT) {
        ilc_gradient_update(&c->filter, &c->hold, c->alpha, c->e, c->du, CTL_N);
    } else if (c->law == LAW_NORM_OPTIMAL) {
        ilc_norm_optimal_update(&c->lq, &c->hold, c->lq_k, c->lq_rinv, c->e, c->du, c->lq_work);
    } else {
        size_t j, n = CTL_N;
        int st = ilc_basis_step(&c->solver, c->estimator, c->e, c->v.y, &c->filter, &c->basis, CTL_DT, CTL_BASIS_RTOL,
                                c->dtheta, c->basis_work, c->ipiv);
        if (st != 0) {
            ERROR(c, "trial %lld could not be completed: instrumental variables: the trial's data-driven regressor is "
                     "singular against the model's instruments at pivot %d; use basis_estimator = ls; the learning "
                     "state was not changed", c->v.trial, st - 1);
            return -1;
        }
        for (j = 0; j < c->solver.p; j++) {
            next_theta[j] = c->v.theta[j] + c->dtheta[j];
        }
        for (i = 0; i < n; i++) { /* du = Phi dtheta, what LearningSession.update returns */
            double du = 0.0;
            for (j = 0; j < c->solver.p; j++) {
                du += c->phi[j * n + i] * c->dtheta[j];
            }
            c->du[i] = du;
        }
    }
    for (i = 0; i < CTL_N; i++) {
        if (CTL_FINAL_FIXED && c->law != LAW_BASIS) {
            c->du[i] += c->dtail[i];
        }
        c->next[i] = c->v.command[i] + c->du[i];
        if (fabs(c->du[i]) > update_max) {
            update_max = fabs(c->du[i]);
        }
    }
    if (c->law == LAW_BASIS) { /* u* + Phi theta exactly, not a sum of corrections */
        basis_command(c, next_theta, c->next);
    }
    i = ilc_first_nonfinite(c->next, CTL_N);
    if (i < CTL_N) {
        ERROR(c, "trial %lld could not be completed: the update is not finite at sample %lu (the learning diverged); "
                 "the learning state was not changed", c->v.trial, (unsigned long)i);
        return -1;
    }
    s = &c->v.history[c->v.n_history]; /* room was made at initialization */
    s->trial = c->v.trial;
    s->settled = m.settled;
    s->settle_s = m.settle_s;
    s->max_abs_error_m = m.max_abs_error_m;
    s->rms_error_m = m.rms_error_m;
    s->error_norm_m = m.error_norm_m;
    s->update_max_m = update_max;
    /* handed to the writer thread: the file is written after this step returns (collect_write reports a failure) */
    if (path[0] != '\0') {
        if (collect_write(c, 1) != 0) { /* an earlier write failed (after a rewind): this trial's is not tried */
            return -1;
        }
        c->written_trial = c->v.trial;
        if (ctl_writer_submit(c->writer, path, &c->fingerprint, c->v.trial + 1, c->next, c->v.history,
                              c->v.n_history + 1, next_theta, c->v.n_theta, msg, sizeof msg) != 0) {
            ERROR(c, "trial %lld could not be completed: %s", c->v.trial, msg);
            return -1;
        }
    }
    memcpy(c->v.command, c->next, sizeof c->v.command);
    if (c->v.n_theta > 0) {
        memcpy(c->v.theta, next_theta, c->v.n_theta * sizeof *c->v.theta);
    }
    c->v.n_history++;
    c->v.trial++;
    if (m.settled) {
        say(c, 0, "trial %lld done: max |y - y*| %.3g m, settling %.3f ms", s->trial, m.max_abs_error_m,
            m.settle_s * 1e3);
    } else {
        say(c, 0, "trial %lld done: max |y - y*| %.3g m, settling not settled", s->trial, m.max_abs_error_m);
    }
    return 0;
}

int ctl_step(Controller *c, double current_time, double step_size)
{
    const double T = CTL_SAMPLE_PERIOD;
    double expected = c->v.start_time + (double)c->v.k * T;
    long long k = c->v.k;
    if (fabs(step_size - T) > 1e-9 * T || fabs(current_time - expected) > 1e-6 * T) {
        char a[JSON_NUM_LEN], b[JSON_NUM_LEN], e[JSON_NUM_LEN], t[JSON_NUM_LEN];
        fmt(current_time, a);
        fmt(step_size, b);
        fmt(expected, e);
        fmt(T, t);
        ERROR(c, "stepped at t = %s s by %s s; expected sample %lld at t = %s s by the sample period %s s", a, b, k, e,
              t);
        return -1;
    }
    if (k < CTL_N) {
        double y = c->v.real[CTL_VR_position_m], err = y - CTL_REFERENCE[k];
        c->v.y[k] = y;
        c->v.real[CTL_VR_tracking_error_m] = err;
        if (fabs(err) > c->v.real[CTL_VR_max_abs_error_m]) {
            c->v.real[CTL_VR_max_abs_error_m] = fabs(err);
        }
    }
    c->v.k = ++k;
    c->v.real[CTL_VR_command_m] = c->v.command[k < CTL_N ? k : CTL_N - 1];
    if (k == CTL_N && !c->v.done) {
        c->v.done = 1;
        return finish_trial(c);
    }
    return c->v.done ? collect_write(c, 0) : 0; /* a write in flight only after the trial's end */
}

int ctl_terminate(Controller *c, int in_step)
{
    if (in_step && c->v.initialized && !c->v.done) {
        say(c, 1, "terminated after %lld of %d samples; the trial is incomplete and the command was not updated",
            c->v.k, CTL_N);
    }
    return collect_write(c, 1);
}

/* ------------------------------------------------------------------ FMU states */
int ctl_snapshot_check(const void *s)
{
    return s != NULL && ((const CtlSnapshot *)s)->magic == SNAPSHOT_MAGIC;
}

CtlSnapshot *ctl_snapshot_take(Controller *c, CtlSnapshot *reuse, int phase)
{
    CtlSnapshot *s = reuse ? reuse : (CtlSnapshot *)c->alloc.allocate(1, sizeof(CtlSnapshot));
    if (s == NULL) {
        return NULL;
    }
    if (values_copy(&c->alloc, &s->v, &c->v) != 0) {
        if (reuse == NULL) c->alloc.release(s);
        return NULL;
    }
    s->magic = SNAPSHOT_MAGIC;
    s->phase = phase;
    return s;
}

int ctl_snapshot_restore(Controller *c, const CtlSnapshot *s, int *phase)
{
    ctl_writer_wait(c->writer); /* the writer borrows the path and the fingerprint */
    if (values_copy(&c->alloc, &c->v, &s->v) != 0 || ctl_writer_reserve(c->writer, c->v.n_history + 1) != 0) {
        ERROR(c, "out of memory restoring an FMU state");
        return -1;
    }
    if (c->v.initialized && configure(c) != 0) {
        return -1;
    }
    *phase = s->phase;
    return 0;
}

void ctl_snapshot_free(Controller *c, CtlSnapshot *s)
{
    if (s == NULL) {
        return;
    }
    values_release(&c->alloc, &s->v);
    s->magic = 0;
    c->alloc.release(s);
}

/* Serialized layout (this FMU build on this platform only): tag, GUID, N, the number of variables,
 * phase, initialized, done, start time, k, trial, the Real and Integer values, each String as
 * (length, bytes), the history (count, entries), the command and the recorded outputs. */
typedef struct {
    unsigned char *w;       /* writing (NULL: only count) */
    const unsigned char *r; /* reading */
    size_t at, size;
    int bad;
} Cursor;

static void io(Cursor *k, void *x, size_t n)
{
    if (n == 0) {
        return;
    }
    if (k->r != NULL) {
        if (k->bad || n > k->size - k->at) {
            k->bad = 1;
            return;
        }
        memcpy(x, k->r + k->at, n);
    } else if (k->w != NULL) {
        memcpy(k->w + k->at, x, n);
    }
    k->at += n;
}

static void io_values(Cursor *k, Values *v, int *phase, const JsonAllocator *a)
{
    unsigned long long n_samples = CTL_N, n_vars = CTL_N_VARIABLES, len, n_hist = v->n_history;
    size_t i;
    int p = *phase;
    char guid[sizeof CTL_GUID], tag[sizeof SERIAL_TAG];
    memcpy(guid, CTL_GUID, sizeof guid);
    memcpy(tag, SERIAL_TAG, sizeof tag);
    io(k, tag, sizeof tag);
    io(k, guid, sizeof guid);
    io(k, &n_samples, sizeof n_samples);
    io(k, &n_vars, sizeof n_vars);
    if (k->r != NULL && (k->bad || memcmp(tag, SERIAL_TAG, sizeof SERIAL_TAG) != 0 ||
                         memcmp(guid, CTL_GUID, sizeof guid) != 0 || n_samples != CTL_N ||
                         n_vars != CTL_N_VARIABLES)) {
        k->bad = 1;
        return;
    }
    io(k, &p, sizeof p);
    io(k, &v->initialized, sizeof v->initialized);
    io(k, &v->done, sizeof v->done);
    io(k, &v->start_time, sizeof v->start_time);
    io(k, &v->k, sizeof v->k);
    io(k, &v->trial, sizeof v->trial);
    io(k, v->real, sizeof v->real);
    io(k, v->integer, sizeof v->integer);
    for (i = 0; i < CTL_N_VARIABLES; i++) {
        if (CTL_VARIABLES[i].type != CTL_STRING) continue;
        len = (k->r == NULL && v->string[i]) ? strlen(v->string[i]) : 0;
        io(k, &len, sizeof len);
        if (k->r != NULL) {
            if (k->bad || len > k->size - k->at) {
                k->bad = 1;
                return;
            }
            v->string[i] = (char *)a->allocate((size_t)len + 1, 1);
            if (v->string[i] == NULL) {
                k->bad = 1;
                return;
            }
            io(k, v->string[i], (size_t)len);
        } else {
            io(k, v->string[i], (size_t)len);
        }
    }
    io(k, &n_hist, sizeof n_hist);
    if (k->r != NULL) {
        if (k->bad || n_hist > (k->size - k->at) / sizeof(CtlSummary)) {
            k->bad = 1;
            return;
        }
        v->history = (CtlSummary *)a->allocate((size_t)n_hist + 1, sizeof(CtlSummary));
        if (v->history == NULL) {
            k->bad = 1;
            return;
        }
        v->n_history = (size_t)n_hist;
        v->cap_history = (size_t)n_hist + 1;
    }
    if (n_hist > 0) {
        io(k, v->history, (size_t)n_hist * sizeof(CtlSummary));
    }
    io(k, v->command, sizeof v->command);
    io(k, v->y, sizeof v->y);
    io(k, &v->n_theta, sizeof v->n_theta);
    if (k->r != NULL && v->n_theta > CTL_MAX_BASIS) {
        k->bad = 1;
        return;
    }
    io(k, v->theta, sizeof v->theta);
    *phase = p;
}

size_t ctl_serialized_size(const CtlSnapshot *s)
{
    Cursor k = {NULL, NULL, 0, 0, 0};
    int phase = s->phase;
    io_values(&k, (Values *)&s->v, &phase, NULL);
    return k.at;
}

void ctl_serialize(const CtlSnapshot *s, unsigned char *buf)
{
    Cursor k = {NULL, NULL, 0, 0, 0};
    int phase = s->phase;
    k.w = buf;
    io_values(&k, (Values *)&s->v, &phase, NULL);
}

CtlSnapshot *ctl_deserialize(Controller *c, const unsigned char *buf, size_t size, CtlSnapshot *reuse,
                             int max_phase)
{
    Cursor k = {NULL, NULL, 0, 0, 0};
    Values v;
    int phase = 0;
    size_t i;
    CtlSnapshot *s;
    memset(&v, 0, sizeof v);
    k.r = buf;
    k.size = size;
    io_values(&k, &v, &phase, &c->alloc);
    for (i = 0; i < CTL_N_VARIABLES && !k.bad; i++) { /* every String variable must have come */
        if (CTL_VARIABLES[i].type == CTL_STRING && v.string[i] == NULL) k.bad = 1;
    }
    if (k.bad || k.at != size || v.k < 0 || v.trial < 0 || phase < 0 || phase > max_phase) {
        values_release(&c->alloc, &v);
        ERROR(c, "the %lu bytes are not an FMU state serialized by this build of the FMU", (unsigned long)size);
        return NULL;
    }
    s = reuse ? reuse : (CtlSnapshot *)c->alloc.allocate(1, sizeof(CtlSnapshot));
    if (s == NULL) {
        values_release(&c->alloc, &v);
        ERROR(c, "out of memory deserializing an FMU state");
        return NULL;
    }
    if (reuse != NULL) {
        values_release(&c->alloc, &reuse->v);
    }
    memcpy(&s->v, &v, sizeof v);
    s->magic = SNAPSHOT_MAGIC;
    s->phase = phase;
    return s;
}

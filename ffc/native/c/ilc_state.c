/*
 * ilc_state.c -- the learning-state file ffcore.learning/1; see ilc_state.h.
 *
 * File access happens only here, and only when the controller is initialized (reading) and at the
 * end of a trial (writing).
 */
#if !defined(_WIN32)
#define _POSIX_C_SOURCE 200809L
#endif

#include "ilc_state.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if defined(_WIN32)
#include <direct.h>
#include <fcntl.h>
#include <io.h>
#include <process.h>
#include <sys/stat.h>
#include <windows.h>
#else
#include <fcntl.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <unistd.h>
#endif

static const char *const SUMMARY_KEYS[] = {"trial", "settle_s", "max_abs_error_m", "rms_error_m", "error_norm_m",
                                           "update_max_m"};
#define N_SUMMARY_KEYS 6
/* written by the Python session (ffcore.session.TrialSummary: the hold check), read and dropped here */
static const char *const OPTIONAL_SUMMARY_KEYS[] = {"holds", "needed_tail_s"};
#define N_OPTIONAL_SUMMARY_KEYS 2

static int optional_summary_key(const char *key)
{
    size_t k;
    for (k = 0; k < N_OPTIONAL_SUMMARY_KEYS; k++) {
        if (strcmp(key, OPTIONAL_SUMMARY_KEYS[k]) == 0) {
            return 1;
        }
    }
    return 0;
}

/* ------------------------------------------------------------------ reading */
static int read_all(const char *path, const JsonAllocator *a, char **text, size_t *len, char *msg, size_t msg_len)
{
    FILE *f = fopen(path, "rb");
    char *buf = NULL;
    size_t cap = 0, used = 0;
    if (f == NULL) {
        if (errno == ENOENT) {
            return 1;
        }
        snprintf(msg, msg_len, "learning-state file '%s' cannot be opened: %s", path, strerror(errno));
        return -1;
    }
    for (;;) {
        size_t got;
        if (used == cap) {
            size_t cap2 = cap ? 2 * cap : 65536;
            char *bigger = (char *)a->allocate(cap2 + 1, 1);
            if (bigger == NULL) {
                snprintf(msg, msg_len, "learning-state file '%s': out of memory reading it", path);
                if (buf) a->release(buf);
                fclose(f);
                return -1;
            }
            if (buf) {
                memcpy(bigger, buf, used);
                a->release(buf);
            }
            buf = bigger;
            cap = cap2;
        }
        got = fread(buf + used, 1, cap - used, f);
        used += got;
        if (got == 0) {
            break;
        }
    }
    if (ferror(f)) {
        snprintf(msg, msg_len, "learning-state file '%s' is corrupt: it cannot be read (%s)", path, strerror(errno));
        a->release(buf);
        fclose(f);
        return -1;
    }
    fclose(f);
    buf[used] = '\0';
    *text = buf;
    *len = used;
    return 0;
}

static int cmp_keys(const void *x, const void *y)
{
    return strcmp(*(const char *const *)x, *(const char *const *)y);
}

/* the fingerprint check, worded as LearningSession.open words it; 0 when they agree */
static int compare_fingerprints(const char *path, const JsonValue *mine, const JsonValue *theirs,
                                const JsonAllocator *a, char *msg, size_t msg_len)
{
    static const JsonValue NONE = {JSON_NULL, 0.0, 0, NULL, 0, 0, NULL, NULL};
    const char **keys, **diff;
    size_t n_mine = mine->count, n_theirs = (theirs && theirs->type == JSON_OBJECT) ? theirs->count : 0;
    size_t i, n = 0, n_diff = 0, used;
    int status = 0;
    keys = (const char **)a->allocate(n_mine + n_theirs + 1, sizeof *keys);
    diff = (const char **)a->allocate(n_mine + n_theirs + 1, sizeof *diff);
    if (keys == NULL || diff == NULL) {
        snprintf(msg, msg_len, "learning-state file '%s': out of memory comparing fingerprints", path);
        if (keys) a->release((void *)keys);
        if (diff) a->release((void *)diff);
        return -1;
    }
    for (i = 0; i < n_mine; i++) keys[n++] = mine->keys[i];
    for (i = 0; i < n_theirs; i++) keys[n++] = theirs->keys[i];
    qsort((void *)keys, n, sizeof *keys, cmp_keys);
    for (i = 0; i < n; i++) {
        const JsonValue *x, *y;
        if (i > 0 && strcmp(keys[i], keys[i - 1]) == 0) {
            continue;
        }
        x = json_get(mine, keys[i]);
        y = theirs && theirs->type == JSON_OBJECT ? json_get(theirs, keys[i]) : NULL;
        if (!json_equal(x ? x : &NONE, y ? y : &NONE)) {
            diff[n_diff++] = keys[i];
        }
    }
    if (n_diff > 0) {
        char there[256], here[256];
        const JsonValue *x = json_get(mine, diff[0]);
        const JsonValue *y = theirs && theirs->type == JSON_OBJECT ? json_get(theirs, diff[0]) : NULL;
        json_repr(y, there, sizeof there);
        json_repr(x, here, sizeof here);
        snprintf(msg, msg_len, "learning-state file '%s' belongs to another session: %s is %s there but %s here "
                 "(differences: [", path, diff[0], there, here);
        for (i = 0; i < n_diff; i++) {
            used = strlen(msg);
            snprintf(msg + used, msg_len - used, "%s'%s'", i ? ", " : "", diff[i]);
        }
        used = strlen(msg);
        snprintf(msg + used, msg_len - used, "])");
        status = -1;
    }
    a->release((void *)keys);
    a->release((void *)diff);
    return status;
}

static int integral_value(const JsonValue *v, long long lo, long long hi, long long *out)
{
    if (v == NULL || v->type != JSON_NUMBER || !isfinite(v->number) || v->number != floor(v->number) ||
        v->number < (double)lo || v->number > (double)hi) {
        return -1;
    }
    *out = (long long)v->number;
    return 0;
}

static int read_summary(const JsonValue *h, size_t index, CtlSummary *s, char *why, size_t why_len)
{
    size_t i, k;
    const JsonValue *v;
    double *fields[4];
    if (h->type != JSON_OBJECT) {
        snprintf(why, why_len, "history[%lu] is not an object", (unsigned long)index);
        return -1;
    }
    for (i = 0; i < h->count; i++) {
        for (k = 0; k < N_SUMMARY_KEYS && strcmp(h->keys[i], SUMMARY_KEYS[k]) != 0; k++) {
        }
        if (k == N_SUMMARY_KEYS && !optional_summary_key(h->keys[i])) {
            snprintf(why, why_len, "history[%lu] has the unexpected key '%s'", (unsigned long)index, h->keys[i]);
            return -1;
        }
    }
    for (k = 0; k < N_SUMMARY_KEYS; k++) {
        if (json_get(h, SUMMARY_KEYS[k]) == NULL) {
            snprintf(why, why_len, "history[%lu] has no '%s'", (unsigned long)index, SUMMARY_KEYS[k]);
            return -1;
        }
    }
    if (integral_value(json_get(h, "trial"), 0, 2147483647LL, &s->trial) != 0) {
        snprintf(why, why_len, "history[%lu]: trial is not an integer >= 0", (unsigned long)index);
        return -1;
    }
    v = json_get(h, "settle_s");
    if (v->type == JSON_NULL) {
        s->settled = 0;
        s->settle_s = 0.0;
    } else if (v->type == JSON_NUMBER && isfinite(v->number)) {
        s->settled = 1;
        s->settle_s = v->number;
    } else {
        snprintf(why, why_len, "history[%lu]: settle_s is neither null nor a finite number", (unsigned long)index);
        return -1;
    }
    fields[0] = &s->max_abs_error_m;
    fields[1] = &s->rms_error_m;
    fields[2] = &s->error_norm_m;
    fields[3] = &s->update_max_m;
    for (k = 2; k < N_SUMMARY_KEYS; k++) {
        v = json_get(h, SUMMARY_KEYS[k]);
        if (v->type != JSON_NUMBER || !isfinite(v->number)) {
            snprintf(why, why_len, "history[%lu]: %s is not a finite number", (unsigned long)index, SUMMARY_KEYS[k]);
            return -1;
        }
        *fields[k - 2] = v->number;
    }
    return 0;
}

int ctl_state_read(const char *path, const JsonValue *fingerprint, double *command, size_t n, double *theta,
                   size_t n_theta, size_t spare, const JsonAllocator *a, CtlStateRead *out, char *msg, size_t msg_len)
{
    char *text = NULL, why[512];
    size_t len = 0, i;
    JsonValue root;
    const JsonValue *v, *cmd, *hist;
    long long trial;
    int status;
    memset(out, 0, sizeof *out);
    status = read_all(path, a, &text, &len, msg, msg_len);
    if (status != 0) {
        return status;
    }
    if (json_parse(text, len, a, &root, why, sizeof why) != 0) {
        snprintf(msg, msg_len, "learning-state file '%s' is corrupt: %s", path, why);
        a->release(text);
        return -1;
    }
    a->release(text);
    status = -1;
    v = json_get(&root, "schema");
    if (root.type != JSON_OBJECT || v == NULL || v->type != JSON_STRING || strcmp(v->string, CTL_STATE_SCHEMA) != 0) {
        snprintf(msg, msg_len, "learning-state file '%s' is not a %s file", path, CTL_STATE_SCHEMA);
        goto done;
    }
    if (compare_fingerprints(path, fingerprint, json_get(&root, "fingerprint"), a, msg, msg_len) != 0) {
        goto done;
    }
    cmd = json_get(&root, "command_m");
    hist = json_get(&root, "history");
    if (cmd == NULL || json_get(&root, "trial") == NULL || hist == NULL) {
        snprintf(msg, msg_len, "learning-state file '%s' is corrupt: it has no '%s'", path,
                 cmd == NULL ? "command_m" : hist == NULL ? "history" : "trial");
        goto done;
    }
    if (integral_value(json_get(&root, "trial"), 0, 2147483647LL, &trial) != 0) {
        snprintf(msg, msg_len, "learning-state file '%s' is corrupt: trial is not an integer >= 0", path);
        goto done;
    }
    if (cmd->type != JSON_ARRAY || cmd->count != n) {
        snprintf(msg, msg_len, "learning-state file '%s' is corrupt: command has shape (%lu,), expected (%lu,) "
                 "finite values", path, (unsigned long)(cmd->type == JSON_ARRAY ? cmd->count : 0), (unsigned long)n);
        goto done;
    }
    for (i = 0; i < n; i++) {
        if (cmd->items[i].type != JSON_NUMBER || !isfinite(cmd->items[i].number)) {
            char bad[64];
            json_repr(&cmd->items[i], bad, sizeof bad);
            snprintf(msg, msg_len, "learning-state file '%s' is corrupt: command_m[%lu] is %s, expected (%lu,) finite "
                     "values", path, (unsigned long)i, bad, (unsigned long)n);
            goto done;
        }
    }
    if (hist->type != JSON_ARRAY) {
        snprintf(msg, msg_len, "learning-state file '%s' is corrupt: history is not a list", path);
        goto done;
    }
    if (n_theta > 0) {
        const JsonValue *th = json_get(&root, "theta");
        if (th == NULL) {
            snprintf(msg, msg_len, "learning-state file '%s' is corrupt: the basis law's file has no 'theta'", path);
            goto done;
        }
        if (th->type != JSON_ARRAY || th->count != n_theta) {
            snprintf(msg, msg_len, "learning-state file '%s' is corrupt: theta has shape (%lu,), expected (%lu,) "
                     "finite values", path, (unsigned long)(th->type == JSON_ARRAY ? th->count : 0),
                     (unsigned long)n_theta);
            goto done;
        }
        for (i = 0; i < n_theta; i++) {
            if (th->items[i].type != JSON_NUMBER || !isfinite(th->items[i].number)) {
                snprintf(msg, msg_len, "learning-state file '%s' is corrupt: theta has shape (%lu,), expected (%lu,) "
                         "finite values", path, (unsigned long)n_theta, (unsigned long)n_theta);
                goto done;
            }
        }
    }
    out->cap_history = hist->count + spare;
    out->history = (CtlSummary *)a->allocate(out->cap_history ? out->cap_history : 1, sizeof(CtlSummary));
    if (out->history == NULL) {
        snprintf(msg, msg_len, "learning-state file '%s': out of memory for its history", path);
        goto done;
    }
    for (i = 0; i < hist->count; i++) {
        if (read_summary(&hist->items[i], i, &out->history[i], why, sizeof why) != 0) {
            snprintf(msg, msg_len, "learning-state file '%s' is corrupt: %s", path, why);
            a->release(out->history);
            memset(out, 0, sizeof *out);
            goto done;
        }
    }
    out->n_history = hist->count;
    out->trial = trial;
    for (i = 0; i < n; i++) {
        command[i] = cmd->items[i].number;
    }
    for (i = 0; i < n_theta; i++) {
        theta[i] = json_get(&root, "theta")->items[i].number;
    }
    status = 0;
done:
    json_free(&root, a);
    return status;
}

/* ------------------------------------------------------------------ writing */
static int is_separator(char c)
{
#if defined(_WIN32)
    return c == '/' || c == '\\';
#else
    return c == '/';
#endif
}

static int folder_exists(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0;
}

static int make_folder(const char *path)
{
#if defined(_WIN32)
    return _mkdir(path);
#else
    return mkdir(path, 0777);
#endif
}

/* create the missing folders above the file `path` (modified in place and restored) */
static int make_parents(char *path)
{
    char *p, *last = NULL, sep;
    for (p = path; *p; p++) {
        if (is_separator(*p)) {
            last = p;
        }
    }
    if (last == NULL || last == path) {
        return 0;
    }
    sep = *last;
    *last = '\0';
    if (folder_exists(path)) {
        *last = sep;
        return 0;
    }
    *last = sep;
    for (p = path + 1; p <= last; p++) {
        if (is_separator(*p)) {
            char c = *p;
            *p = '\0';
            if (!folder_exists(path) && make_folder(path) != 0 && errno != EEXIST) {
                *p = c;
                return -1;
            }
            *p = c;
        }
    }
    return 0;
}

/* create `tmp` exclusively (mode 0666 less the umask) and open it for writing */
static FILE *create_exclusive(const char *tmp)
{
#if defined(_WIN32)
    int fd = _open(tmp, _O_CREAT | _O_EXCL | _O_WRONLY | _O_BINARY, _S_IREAD | _S_IWRITE);
    return fd < 0 ? NULL : _fdopen(fd, "wb");
#else
    int fd = open(tmp, O_CREAT | O_EXCL | O_WRONLY, 0666);
    FILE *f;
    if (fd < 0) {
        return NULL;
    }
    f = fdopen(fd, "wb");
    if (f == NULL) {
        close(fd);
    }
    return f;
#endif
}

static int replace_file(const char *tmp, const char *path)
{
#if defined(_WIN32)
    return MoveFileExA(tmp, path, MOVEFILE_REPLACE_EXISTING | MOVEFILE_WRITE_THROUGH) ? 0 : -1;
#else
    return rename(tmp, path);
#endif
}

static void write_body(FILE *f, const JsonValue *fingerprint, long long trial, const double *command, size_t n,
                       const CtlSummary *history, size_t n_history, const double *theta, size_t n_theta)
{
    char num[JSON_NUM_LEN];
    size_t i;
    fputs("{\"schema\": \"" CTL_STATE_SCHEMA "\", \"fingerprint\": ", f);
    json_write_value(f, fingerprint);
    fprintf(f, ", \"trial\": %lld, \"command_m\": [", trial);
    for (i = 0; i < n; i++) {
        json_format_float(command[i], num);
        fputs(i ? ", " : "", f);
        fputs(num, f);
    }
    fputs("], \"history\": [", f);
    for (i = 0; i < n_history; i++) {
        const CtlSummary *s = &history[i];
        fprintf(f, "%s{\"trial\": %lld, \"settle_s\": ", i ? ", " : "", s->trial);
        if (s->settled) {
            json_format_float(s->settle_s, num);
            fputs(num, f);
        } else {
            fputs("null", f);
        }
        json_format_float(s->max_abs_error_m, num);
        fprintf(f, ", \"max_abs_error_m\": %s", num);
        json_format_float(s->rms_error_m, num);
        fprintf(f, ", \"rms_error_m\": %s", num);
        json_format_float(s->error_norm_m, num);
        fprintf(f, ", \"error_norm_m\": %s", num);
        json_format_float(s->update_max_m, num);
        fprintf(f, ", \"update_max_m\": %s}", num);
    }
    fputs("]", f);
    if (n_theta > 0) {
        fputs(", \"theta\": [", f);
        for (i = 0; i < n_theta; i++) {
            json_format_float(theta[i], num);
            fputs(i ? ", " : "", f);
            fputs(num, f);
        }
        fputs("]", f);
    }
    fputs("}\n", f);
}

int ctl_state_write(const char *path, const JsonValue *fingerprint, long long trial, const double *command,
                    size_t n, const CtlSummary *history, size_t n_history, const double *theta, size_t n_theta,
                    char *msg, size_t msg_len)
{
    size_t len = strlen(path), i;
    const char *base = path;
    char *tmp;
    FILE *f = NULL;
    int attempt, failed;
    for (i = 0; i < len; i++) {
        if (is_separator(path[i])) {
            base = path + i + 1;
        }
    }
    if (*base == '\0') {
        snprintf(msg, msg_len, "learning_state_file = '%s' names a folder, not a file", path);
        return -1;
    }
    tmp = (char *)malloc(len + 64);
    if (tmp == NULL) {
        snprintf(msg, msg_len, "learning-state file '%s': out of memory", path);
        return -1;
    }
    memcpy(tmp, path, len + 1);
    if (make_parents(tmp) != 0) {
        snprintf(msg, msg_len, "learning-state file '%s': its folder cannot be created: %s", path, strerror(errno));
        free(tmp);
        return -1;
    }
    for (attempt = 0; attempt < 100 && f == NULL; attempt++) {
        /* .<name>.<pid>-<instance>-<attempt>.tmp beside the file, as ffcore.atomic names its own */
        snprintf(tmp, len + 64, "%.*s.%s.%ld-%lx-%d.tmp", (int)(base - path), path, base,
#if defined(_WIN32)
                 (long)_getpid(),
#else
                 (long)getpid(),
#endif
                 (unsigned long)((size_t)command & 0xffffffUL), attempt);
        f = create_exclusive(tmp);
        if (f == NULL && errno != EEXIST) {
            break;
        }
    }
    if (f == NULL) {
        snprintf(msg, msg_len, "learning-state file '%s': the temporary file '%s' cannot be created: %s", path, tmp,
                 strerror(errno));
        free(tmp);
        return -1;
    }
    write_body(f, fingerprint, trial, command, n, history, n_history, theta, n_theta);
    failed = fflush(f) != 0 || ferror(f);
#if !defined(_WIN32)
    if (!failed) {
        failed = fsync(fileno(f)) != 0;
    }
#endif
    if (fclose(f) != 0) {
        failed = 1;
    }
    if (failed || replace_file(tmp, path) != 0) {
        int err = errno;
        remove(tmp);
        snprintf(msg, msg_len, "learning-state file '%s' was not written (%s); the previous file, if any, is kept",
                 path, strerror(err));
        free(tmp);
        return -1;
    }
    free(tmp);
    return 0;
}

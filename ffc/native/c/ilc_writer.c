/*
 * ilc_writer.c -- the learning-state file written off the calling thread; see ilc_writer.h.
 */
#if !defined(_WIN32)
#define _POSIX_C_SOURCE 200809L
#define CTL_WRITER_THREADS 1
#else
#define CTL_WRITER_THREADS 0
#endif

#include "ilc_writer.h"

#include <stdio.h>
#include <string.h>

#if CTL_WRITER_THREADS
#include <pthread.h>
#endif

struct CtlWriter {
    JsonAllocator alloc;
    int threaded; /* the thread runs (else every write happens in ctl_writer_submit) */
#if CTL_WRITER_THREADS
    pthread_t thread;
    pthread_mutex_t lock;
    pthread_cond_t wake; /* to the thread: a state was handed over, or quit */
    pthread_cond_t done; /* from the thread: the write in flight is finished */
#endif
    int pending; /* a state was handed over and its write is not finished (under lock) */
    int quit;    /* under lock */
    int failed;  /* a write failed and the failure was not collected (under lock) */
    char msg[CTL_WRITER_MSG];
    /* the state in flight: owned by the thread while pending */
    const char *path;
    const JsonValue *fingerprint;
    long long trial;
    size_t n, n_history, cap_history, n_theta, max_theta;
    double *command, *theta;
    CtlSummary *history;
};

#if CTL_WRITER_THREADS
static void *run(void *arg)
{
    CtlWriter *w = (CtlWriter *)arg;
    char msg[CTL_WRITER_MSG];
    pthread_mutex_lock(&w->lock);
    for (;;) {
        int failed;
        while (!w->pending && !w->quit) {
            pthread_cond_wait(&w->wake, &w->lock);
        }
        if (!w->pending) { /* quit, nothing left to write */
            break;
        }
        pthread_mutex_unlock(&w->lock);
        msg[0] = '\0';
        failed = ctl_state_write(w->path, w->fingerprint, w->trial, w->command, w->n, w->history, w->n_history,
                                 w->theta, w->n_theta, msg, sizeof msg) != 0;
        pthread_mutex_lock(&w->lock);
        if (failed) {
            w->failed = 1;
            memcpy(w->msg, msg, sizeof w->msg);
        }
        w->pending = 0;
        pthread_cond_broadcast(&w->done);
    }
    pthread_mutex_unlock(&w->lock);
    return NULL;
}
#endif

CtlWriter *ctl_writer_create(const JsonAllocator *a, size_t n, size_t max_theta)
{
    CtlWriter *w = (CtlWriter *)a->allocate(1, sizeof(CtlWriter));
    if (w == NULL) {
        return NULL;
    }
    w->alloc = *a;
    w->n = n;
    w->max_theta = max_theta;
    w->command = (double *)a->allocate(n > 0 ? n : 1, sizeof(double));
    w->theta = (double *)a->allocate(max_theta > 0 ? max_theta : 1, sizeof(double));
    if (w->command == NULL || w->theta == NULL) {
        ctl_writer_destroy(w);
        return NULL;
    }
#if CTL_WRITER_THREADS
    if (pthread_mutex_init(&w->lock, NULL) == 0) {
        if (pthread_cond_init(&w->wake, NULL) == 0) {
            if (pthread_cond_init(&w->done, NULL) == 0) {
                if (pthread_create(&w->thread, NULL, run, w) == 0) {
                    w->threaded = 1;
                    return w;
                }
                pthread_cond_destroy(&w->done);
            }
            pthread_cond_destroy(&w->wake);
        }
        pthread_mutex_destroy(&w->lock);
    }
#endif
    return w; /* no thread: ctl_writer_submit writes in the calling thread */
}

void ctl_writer_destroy(CtlWriter *w)
{
    if (w == NULL) {
        return;
    }
#if CTL_WRITER_THREADS
    if (w->threaded) {
        pthread_mutex_lock(&w->lock);
        w->quit = 1;
        pthread_cond_signal(&w->wake);
        pthread_mutex_unlock(&w->lock);
        pthread_join(w->thread, NULL); /* after the write in flight, if any */
        pthread_cond_destroy(&w->done);
        pthread_cond_destroy(&w->wake);
        pthread_mutex_destroy(&w->lock);
    }
#endif
    if (w->command != NULL) w->alloc.release(w->command);
    if (w->theta != NULL) w->alloc.release(w->theta);
    if (w->history != NULL) w->alloc.release(w->history);
    w->alloc.release(w);
}

/* take the lock (block: once no write is in flight); no-ops without a thread */
static void enter(CtlWriter *w, int block)
{
#if CTL_WRITER_THREADS
    if (w->threaded) {
        pthread_mutex_lock(&w->lock);
        while (block && w->pending) {
            pthread_cond_wait(&w->done, &w->lock);
        }
    }
#else
    (void)w, (void)block;
#endif
}

static void leave(CtlWriter *w)
{
#if CTL_WRITER_THREADS
    if (w->threaded) {
        pthread_mutex_unlock(&w->lock);
    }
#else
    (void)w;
#endif
}

void ctl_writer_wait(CtlWriter *w)
{
    enter(w, 1);
    leave(w);
}

int ctl_writer_collect(CtlWriter *w, int block, char *msg, size_t msg_len)
{
    int failed;
    enter(w, block);
    failed = w->failed;
    if (failed) {
        snprintf(msg, msg_len, "%s", w->msg);
        w->failed = 0;
    }
    leave(w);
    return failed ? -1 : 0;
}

int ctl_writer_reserve(CtlWriter *w, size_t n_history)
{
    CtlSummary *h;
    ctl_writer_wait(w);
    if (n_history <= w->cap_history) {
        return 0;
    }
    h = (CtlSummary *)w->alloc.allocate(n_history, sizeof(CtlSummary));
    if (h == NULL) {
        return -1;
    }
    if (w->history != NULL) {
        w->alloc.release(w->history);
    }
    w->history = h;
    w->cap_history = n_history;
    return 0;
}

int ctl_writer_submit(CtlWriter *w, const char *path, const JsonValue *fingerprint, long long trial,
                      const double *command, const CtlSummary *history, size_t n_history, const double *theta,
                      size_t n_theta, char *msg, size_t msg_len)
{
    if (ctl_writer_collect(w, 1, msg, msg_len) != 0) {
        return -1;
    }
    if (n_history > w->cap_history || n_theta > w->max_theta) { /* not reserved: write here, as without a thread */
        return ctl_state_write(path, fingerprint, trial, command, w->n, history, n_history, theta, n_theta, msg,
                               msg_len);
    }
    w->path = path;
    w->fingerprint = fingerprint;
    w->trial = trial;
    memcpy(w->command, command, w->n * sizeof *command);
    if (n_history > 0) {
        memcpy(w->history, history, n_history * sizeof *history);
    }
    w->n_history = n_history;
    if (n_theta > 0) {
        memcpy(w->theta, theta, n_theta * sizeof *theta);
    }
    w->n_theta = n_theta;
#if CTL_WRITER_THREADS
    if (w->threaded) {
        enter(w, 0);
        w->pending = 1;
        pthread_cond_signal(&w->wake);
        leave(w);
        return 0;
    }
#endif
    return ctl_state_write(path, fingerprint, trial, w->command, w->n, w->history, n_history, w->theta, n_theta, msg,
                           msg_len);
}

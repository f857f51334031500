/*
 * ilc_writer.h -- the learning-state file written off the calling thread.
 *
 * The trial's last fmi2DoStep / fmi3DoStep hands the next trial's state to a writer thread started
 * at instantiation and returns; the thread writes the file with ctl_state_write (ilc_state.c: a
 * temporary file in the same folder, fsync, rename over the old file), so the write stays atomic:
 * a run killed mid-write leaves the previous file whole, never a half file.
 *
 * One state is in flight at a time. The writer keeps its own copy of what changes from trial to
 * trial (the trial number, the command, the history, theta: copied into buffers allocated at
 * instantiation and at initialization, so the hand-over allocates nothing and opens no file) and
 * borrows the two things that only change outside step mode (the path, the fingerprint): whoever
 * changes or frees them calls ctl_writer_wait first. A hand-over while the previous write still runs
 * (a rewind with fmi2SetFMUstate to before the trial's end, then the end again) waits for it.
 *
 * A failed write is kept until the caller collects it (ctl_writer_collect): the writer
 * thread never calls the host's logger or allocator. Without POSIX threads (Windows builds) the state
 * is written in the calling thread, at the hand-over, as before.
 */
#ifndef FFC_ILC_WRITER_H
#define FFC_ILC_WRITER_H

#include <stddef.h>

#include "ilc_json.h"
#include "ilc_state.h"

#define CTL_WRITER_MSG 2048

typedef struct CtlWriter CtlWriter;

/* n: samples of a command; max_theta: room for theta. NULL when out of memory. Starts the thread
 * (when that fails the writer writes in the calling thread). */
CtlWriter *ctl_writer_create(const JsonAllocator *a, size_t n, size_t max_theta);
/* waits for a write in flight, stops the thread, frees everything; an uncollected failure is lost
 * (collect it first) */
void ctl_writer_destroy(CtlWriter *w);

/* room for a history of n_history entries (waits for a write in flight); 0, or -1 out of memory */
int ctl_writer_reserve(CtlWriter *w, size_t n_history);

/* Hand over a state (copied; path and fingerprint borrowed until the write is done). 0: handed over
 * (or, without a thread, written); -1: an uncollected earlier failure, or (without a thread, or with
 * too little room reserved: then written here) this write failed -- the reason in msg, nothing handed
 * over, the file untouched by this call. */
int ctl_writer_submit(CtlWriter *w, const char *path, const JsonValue *fingerprint, long long trial,
                      const double *command, const CtlSummary *history, size_t n_history, const double *theta,
                      size_t n_theta, char *msg, size_t msg_len);

/* wait until no write is in flight (the file is then on disk, or the write failed) */
void ctl_writer_wait(CtlWriter *w);
/* Collect a failed write: -1 with the reason in msg (then forgotten), else 0. block: ctl_writer_wait
 * first (else a write still in flight is not looked at). */
int ctl_writer_collect(CtlWriter *w, int block, char *msg, size_t msg_len);

#endif /* FFC_ILC_WRITER_H */

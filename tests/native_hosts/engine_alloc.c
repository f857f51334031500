/*
 * engine_alloc.c -- the plant engine's memory through a caller's allocator (a test tool).
 *
 * Usage: engine_alloc FAIL_AT
 *   FAIL_AT 0: no allocation fails; k >= 1: the k-th call of the allocator returns NULL.
 *
 * Builds a 2-mode stage with friction and an input delay through plant_model_init, plant_state_init and
 * plant_cache_init with a counting allocator, gives it a new command every microsecond for 30 us (25 of
 * them waiting in the delay queue at once: the queue grows from 8 to 32 entries), copies the state (once
 * with 16 commands waiting, into a fresh state whose queue the copy fills exactly),
 * sets a third state from plant_state_get's arrays, steps all three on, runs a whole record with plant_run
 * against the same record stepped (the step cache cleared between), and releases everything. The
 * same run through the heap versions (plant_model_new ..., the default allocator) gives the reference
 * position. Prints one line of "name value" pairs:
 *   allocations A releases R outstanding O foreign F memory M other X position P heap_position H same S
 * (outstanding: allocated and never released; foreign: released but never allocated here, or twice;
 * memory: calls that returned PLANT_MEMORY; other: calls that returned another code than OK or MEMORY;
 * same: the three states' positions agree with each other; run_same: plant_run's record of a whole command, into
 * arrays of exactly its length, is the record stepped with plant_advance after plant_cache_clear).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "plant_engine.h"

#define MAX_LIVE 256
static void *live[MAX_LIVE];
static int n_live, n_alloc, n_release, n_foreign, fail_at;

static void *counting_allocate(size_t nobj, size_t size)
{
    void *p;
    n_alloc++;
    if (fail_at > 0 && n_alloc == fail_at) {
        return NULL;
    }
    p = calloc(nobj, size);
    if (p != NULL && n_live < MAX_LIVE) {
        live[n_live++] = p;
    }
    return p;
}

static void counting_release(void *obj)
{
    int i;
    n_release++;
    for (i = 0; i < n_live; i++) {
        if (live[i] == obj) {
            live[i] = live[--n_live];
            free(obj);
            return;
        }
    }
    n_foreign++;
}

static const double LAM_RE[2] = {-1000.0, -1000.0}, LAM_IM[2] = {5000.0, -5000.0};
static const double B_RE[2] = {0.5, 0.5}, B_IM[2] = {-0.1, 0.1};
static const double C_RE[2] = {2000.0, 2000.0}, C_IM[2] = {300.0, -300.0};

static PlantParameters parameters(void)
{
    PlantParameters p;
    memset(&p, 0, sizeof p);
    p.coulomb_n = 1.0;
    p.stribeck_n = 0.5;
    p.stribeck_velocity_m_s = 2e-3;
    p.stick_velocity_m_s = 1e-4;
    p.servo_stiffness_n_m = 2.0e6;
    p.servo_bandwidth_hz = 300.0;
    p.servo_damping = 0.7;
    p.mode_damping_scale = 1.0;
    p.input_delay_s = 2.5e-5;
    p.substep_s = 1.25e-6;
    return p;
}

static int n_memory, n_other;

static int note(int rc)
{
    if (rc == PLANT_MEMORY) {
        n_memory++;
    } else if (rc != PLANT_OK) {
        n_other++;
    }
    return rc;
}

/* plant_run over a whole record from rest, into arrays of exactly its length, against the same record stepped
 * with plant_advance (a forgotten cache, plant_cache_clear, in between): 1 when every sample agrees */
static int whole_run(const PlantModel *m, PlantState *a, PlantState *b, PlantStepCache *cache)
{
    enum { COUNT = 60 };
    double *u = malloc(COUNT * sizeof(double)), *y = malloc(COUNT * sizeof(double));
    double *v = malloc(COUNT * sizeof(double)), *ym = malloc(COUNT * sizeof(double));
    long long k, done = -1, d = plant_quanta(m, 1e-5);
    int same;
    for (k = 0; k < COUNT; k++) {
        u[k] = k < 5 ? 0.0 : 1e-6 * (double)(k % 7);
    }
    plant_state_reset(a);
    plant_state_reset(b);
    same = note(plant_run(m, a, cache, u, COUNT, d, NULL, y, v, ym, &done)) == PLANT_OK && done == COUNT;
    plant_cache_clear(cache);
    for (k = 0; k < COUNT; k++) {
        same = same && y[k] == plant_position(m, b) && v[k] == plant_velocity(m, b)
               && ym[k] == plant_measure(m, y[k], 0.0);
        note(plant_advance(m, b, cache, u[k], d));
    }
    same = same && plant_position(m, a) == plant_position(m, b);
    free(u);
    free(y);
    free(v);
    free(ym);
    return same;
}

int main(int argc, char **argv)
{
    PlantAllocator alloc = {counting_allocate, counting_release};
    PlantModal modal = {2, LAM_RE, LAM_IM, B_RE, B_IM, C_RE, C_IM, 0.0};
    PlantParameters p = parameters();
    PlantModel m;
    PlantState st, st2, st3, st4;
    PlantStepCache cache;
    PlantScalars s;
    double z_re[2], z_im[2], pend_u[64], pos = 0.0, heap_pos = 0.0;
    long long pend_at[64], d;
    int k, ok_m, ok_s, ok_s2, ok_s3, ok_s4, ok_c, same = 1, run_same = 0;
    PlantModel *hm;
    PlantState *hs;
    PlantStepCache *hc;

    if (argc != 2) {
        fprintf(stderr, "usage: engine_alloc FAIL_AT\n");
        return 1;
    }
    fail_at = atoi(argv[1]);
    ok_m = note(plant_model_init(&m, &modal, &p, &alloc)) == PLANT_OK;
    ok_s = note(plant_state_init(&st, 2, &alloc)) == PLANT_OK;
    ok_s2 = note(plant_state_init(&st2, 2, &alloc)) == PLANT_OK;
    ok_s3 = note(plant_state_init(&st3, 2, &alloc)) == PLANT_OK;
    ok_s4 = note(plant_state_init(&st4, 2, &alloc)) == PLANT_OK;
    ok_c = note(plant_cache_init(&cache, 2, &alloc)) == PLANT_OK;
    if (ok_m && ok_s && ok_s2 && ok_s3 && ok_c) { /* st4 is optional: its failure is one more MEMORY */
        d = plant_quanta(&m, 1e-6);
        for (k = 0; k < 30; k++) {
            note(plant_advance(&m, &st, &cache, 1e-6 * (k + 1), d));
            if (k == 15 && ok_s4 && note(plant_state_copy(&st4, &st)) == PLANT_OK) {
                /* 16 commands waiting: the copy's queue is exactly full (16 of 16) */
                same = same && st4.s.n_pending == 16 && plant_position(&m, &st4) == plant_position(&m, &st);
            }
        }
        if (note(plant_state_copy(&st2, &st)) == PLANT_OK && st.s.n_pending <= 64) {
            plant_state_get(&st, &s, z_re, z_im, pend_at, pend_u);
            if (note(plant_state_set(&st3, &s, z_re, z_im, pend_at, pend_u)) == PLANT_OK) {
                for (k = 0; k < 40; k++) {
                    note(plant_advance(&m, &st, &cache, -2e-6 * k, d));
                    note(plant_advance(&m, &st2, &cache, -2e-6 * k, d));
                    note(plant_advance(&m, &st3, &cache, -2e-6 * k, d));
                    same = same && plant_position(&m, &st) == plant_position(&m, &st2)
                           && plant_position(&m, &st) == plant_position(&m, &st3);
                }
                pos = plant_position(&m, &st);
            }
        }
        run_same = whole_run(&m, &st2, &st3, &cache);
    }
    if (ok_c) {
        plant_cache_release(&cache);
    }
    if (ok_s4) {
        plant_state_release(&st4);
    }
    if (ok_s3) {
        plant_state_release(&st3);
    }
    if (ok_s2) {
        plant_state_release(&st2);
    }
    if (ok_s) {
        plant_state_release(&st);
    }
    if (ok_m) {
        plant_model_release(&m);
    }

    /* the reference: the heap versions, the default allocator */
    hm = plant_model_new(&modal, &p);
    hs = plant_state_new(2);
    hc = plant_cache_new(2);
    if (hm == NULL || hs == NULL || hc == NULL) {
        fprintf(stderr, "the heap versions failed\n");
        return 2;
    }
    d = plant_quanta(hm, 1e-6);
    for (k = 0; k < 30; k++) {
        plant_advance(hm, hs, hc, 1e-6 * (k + 1), d);
    }
    for (k = 0; k < 40; k++) {
        plant_advance(hm, hs, hc, -2e-6 * k, d);
    }
    heap_pos = plant_position(hm, hs);
    plant_cache_free(hc);
    plant_state_free(hs);
    plant_model_free(hm);

    printf("allocations %d releases %d outstanding %d foreign %d memory %d other %d position %.17g "
           "heap_position %.17g same %d run_same %d\n", n_alloc, n_release, n_live, n_foreign, n_memory, n_other, pos,
           heap_pos, same, run_same);
    return 0;
}

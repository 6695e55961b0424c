/*
 * Tests of the cstsim C core through its public API (cstsim.h) only: the
 * built-in scenarios and their energy, heat and kinematic balances, the HTC
 * table-edge facts, model reuse and cst_clone_setup, reentrancy across
 * interleaved models and threads, batches; test_api.c adds the tables and the
 * error paths, test_support.c the configurations and the reporting.  Each
 * check prints one line, "ok - ..." or "not ok - ...", in the manner of TAP;
 * lines starting with '#' are diagnostics.  The exit status is 1 if any check
 * failed.
 *
 * Build (core/Makefile and tests/test_c_core.py do this, with and without
 * sanitizers):
 *   gcc -std=c11 -I core/include -I core/src core/tests/test_core.c \
 *       core/tests/test_api.c core/tests/test_support.c core/src/[a-z]*.c -lm -pthread
 */
#define _POSIX_C_SOURCE 200809L

#include "test_support.h"
#include "internal.h" /* the belt: its Jacobian against its rates; the HTC history */

#include <float.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- 1. the built-in scenarios and their balances ----------------------------- */

static void test_scenario(int which, result *r)
{
    const scenario *s = &SCENARIOS[which];
    run_scenario(which, r);
    if (!check(r->rc == 0, "%s: cst_run succeeds", s->name)) {
        note("rc = %d: %s", r->rc, r->err);
        return;
    }
    const int expect = (int)floor(s->t_end / s->dt_out + 1e-9) + 1;
    const double *last = r->rows + (size_t)(r->n_rows - 1) * NOUT;
    check(r->n_rows == expect && last[CST_OUT_TIME] == s->t_end && r->rows[CST_OUT_TIME] == 0.0,
          "%s: %d output rows from 0 to %g s (got %d, last at %.17g)", s->name, expect, s->t_end,
          r->n_rows, last[CST_OUT_TIME]);

    int finite = 1, monotone = 1;
    for (int i = 0; i < r->n_rows; i++) {
        for (int k = 0; k < NOUT; k++)
            if (!isfinite(r->rows[(size_t)i * NOUT + k])) {
                if (finite)
                    note("first non-finite output: row %d, %s", i, cst_output_name(k));
                finite = 0;
            }
        if (i > 0 && !(r->rows[(size_t)i * NOUT] > r->rows[(size_t)(i - 1) * NOUT]))
            monotone = 0;
    }
    check(finite, "%s: every output on every row is finite", s->name);
    check(monotone, "%s: output times increase", s->name);

    const cst_summary *sm = &r->summary;
    note("%s: peak %.6f degC at %.4f s, clutch heat %.6e J, lockup %g s, breakaway %g s",
         s->name, sm->peak_disc_temperature, sm->time_of_peak, sm->clutch_heat, sm->lockup_time,
         sm->breakaway_time);

    if (s->gearbox) {
        const double dke = sm->kinetic_energy_end - sm->kinetic_energy_start;
        const double res = sm->input_work - sm->load_work - sm->clutch_heat - dke;
        const double scale =
            fmax(max3(sm->input_work, sm->load_work, sm->clutch_heat), fabs(dke));
        check(scale > 0.0 && fabs(res) <= 1e-6 * scale,
              "%s: energy balance W_in - W_load - Q - dE_kin closes to %.2e of the largest term",
              s->name, scale > 0.0 ? fabs(res) / scale : INFINITY);

        /* Eq. 3.1 on every row: omega_C (1 + alpha) = alpha omega_S + omega_R */
        const double alpha = 24.0 / 96.0;
        double worst = 0.0;
        int bad_row = -1;
        for (int i = 0; i < r->n_rows; i++) {
            const double *row = r->rows + (size_t)i * NOUT;
            const double wS = row[CST_OUT_OMEGA_SUN], wC = row[CST_OUT_OMEGA_CARRIER],
                         wR = row[CST_OUT_OMEGA_RING];
            const double rel = fabs(wC * (1.0 + alpha) - alpha * wS - wR) / fabs(wS);
            if (!(rel <= worst)) {
                worst = rel;
                bad_row = i;
            }
        }
        check(worst <= 1e-9, "%s: kinematic constraint holds on every row (worst %.2e of "
                             "|omega_sun|, row %d)",
              s->name, worst, bad_row);
    }

    const double q = sm->clutch_heat, st = sm->stored_heat, cool = sm->cooling_heat;
    const double scale = max3(q, st, cool);
    check(scale > 0.0 && fabs(q - st - cool) <= 1e-6 * scale,
          "%s: heat balance Q - Q_stored - Q_cool closes to %.2e of the largest term", s->name,
          scale > 0.0 ? fabs(q - st - cool) / scale : INFINITY);
}

static void test_scenario_events(const result *res)
{
    /* what the scenario descriptions promise */
    const cst_summary *a = &res[CST_START].summary, *b = &res[GEAR_RAMP].summary;
    check(isfinite(a->breakaway_time) && isfinite(a->lockup_time) &&
              a->breakaway_time < a->lockup_time,
          "cst-start: the belt breaks away (%.3f s) before the clutch locks (%.3f s)",
          a->breakaway_time, a->lockup_time);
    check(isfinite(b->lockup_time) && b->lockup_time > 15.0 && b->lockup_time < 60.0,
          "gear-ramp: the clutch locks during the run (%.3f s)", b->lockup_time);
    const double *last = res[GEAR_RAMP].rows + (size_t)(res[GEAR_RAMP].n_rows - 1) * NOUT;
    check(last[CST_OUT_LOCKED] == 1.0 && fabs(last[CST_OUT_OMEGA_RING]) < 1e-9,
          "gear-ramp: the ring stands still at the end (omega_ring = %.3g rad/s)",
          last[CST_OUT_OMEGA_RING]);
}

/* The time the ring slipped and, of it, the time the HTC table was read at or
 * beyond its grid's edge (18 kN, 200 rpm): the core counts them per accepted
 * step from its modes; here they are estimated from the output rows, which
 * is good to one output interval per change of either flag.  The peak's flag
 * is read on the row nearest the peak. */
static void test_table_edge(const result *res)
{
    for (int w = 0; w < N_SCENARIOS; w++) {
        const scenario *s = &SCENARIOS[w];
        const result *r = &res[w];
        if (r->rc != 0)
            continue;
        const cst_summary *sm = &r->summary;
        double slip_est = 0.0, edge_est = 0.0, nearest = INFINITY;
        int changes = 0, prev_slip = -1, prev_edge = -1;
        double edge_at_peak = -1.0;
        for (int i = 0; i < r->n_rows; i++) {
            const double *row = r->rows + (size_t)i * NOUT;
            const int slip = row[CST_OUT_LOCKED] == 0.0;
            const int edge = slip && (row[CST_OUT_HTC_LOOKUP_FORCE] >= 18e3 ||
                                      row[CST_OUT_HTC_LOOKUP_SPEED] >= 200.0 * RPM);
            if (i + 1 < r->n_rows) {
                const double dt = row[NOUT + CST_OUT_TIME] - row[CST_OUT_TIME];
                slip_est += slip ? dt : 0.0;
                edge_est += edge ? dt : 0.0;
            }
            changes += i > 0 && (slip != prev_slip || edge != prev_edge);
            prev_slip = slip;
            prev_edge = edge;
            if (fabs(row[CST_OUT_TIME] - sm->time_of_peak) < nearest) {
                nearest = fabs(row[CST_OUT_TIME] - sm->time_of_peak);
                edge_at_peak = edge ? 1.0 : 0.0;
            }
        }
        const double tol = s->dt_out * (changes + 1);
        check(fabs(sm->slip_duration - slip_est) <= tol &&
                  fabs(sm->htc_edge_duration - edge_est) <= tol && sm->htc_edge_duration >= 0.0 &&
                  sm->htc_edge_duration <= sm->slip_duration && sm->slip_duration <= s->t_end &&
                  sm->peak_at_htc_edge == edge_at_peak,
              "%s: slipped %.4f s (rows: %.2f), %.4f s of them at the HTC table's edge (rows: "
              "%.2f), peak there: %g (row: %g)",
              s->name, sm->slip_duration, slip_est, sm->htc_edge_duration, edge_est,
              sm->peak_at_htc_edge, edge_at_peak);
    }
    /* the equivalent map at CST scale is read beyond 200 rpm while the ring
     * runs fast, the small clutch's step stays inside the grid */
    check(res[CST_START].summary.htc_edge_duration > 10.0 &&
              res[THERMAL_STEP].summary.htc_edge_duration == 0.0 &&
              res[THERMAL_STEP].summary.slip_duration == 240.0,
          "table edge: cst-start reads it for %.1f s, thermal-step never and slips throughout",
          res[CST_START].summary.htc_edge_duration);

    cst_model *m = make_scenario(CST_START, 0.0);
    set(m, "thermal.htc", 375.0);
    result c;
    run_model(m, &SCENARIOS[CST_START], &c);
    check(c.rc == 0 && c.summary.htc_edge_duration == 0.0 && c.summary.peak_at_htc_edge == 0.0 &&
              c.summary.slip_duration > 10.0,
          "table edge: a constant HTC has no edge (slip %.1f s)", c.summary.slip_duration);
    free(c.rows);
    cst_free(m);

    /* Model Exchange: the time passes where the importer completes steps */
    m = make_scenario(THERMAL_STEP, 0.0);
    cst_summary a, b;
    int ok = cst_initialize(m, 0.0) == 0;
    for (int k = 1; k <= 10 && ok; k++)
        ok = cst_set_time(m, 0.5 * k) == 0 && cst_completed_step(m) == 0;
    ok = ok && cst_get_summary(m, &a) == 0 && cst_set_time(m, 4.0) == 0 &&
         cst_completed_step(m) == 0 && cst_set_time(m, 6.0) == 0 && cst_completed_step(m) == 0 &&
         cst_get_summary(m, &b) == 0;
    check(ok && a.slip_duration == 5.0 && b.slip_duration == 6.0,
          "table edge: completed Model Exchange steps count the slip time (%g s after 5 s, %g s "
          "after going back to 4 s and on to 6 s)",
          a.slip_duration, b.slip_duration);
    cst_free(m);
}

/* ---- 2. model reuse and cst_clone_setup ----------------------------------------- */

static void test_reuse_and_clone(const result *solo)
{
    const scenario *s = &SCENARIOS[CST_START];
    cst_model *m = make_scenario(CST_START, 0.0);
    cst_model *early = cst_clone_setup(m); /* clone of a model never initialised */
    result r1, r2, r3, r4;
    run_model(m, s, &r1);
    run_model(m, s, &r2); /* initialise the same model again */
    check(same_result(&r1, solo), "determinism: a second model of cst-start reproduces the first "
                                  "run bit for bit");
    check(same_result(&r1, &r2), "reuse: re-initialising a model and running again gives the "
                                 "identical result");

    cst_model *late = cst_clone_setup(m); /* clone of a model that has run */
    if (check(early && late, "clone: cst_clone_setup returns a model")) {
        run_model(early, s, &r3);
        run_model(late, s, &r4);
        check(same_result(&r3, solo), "clone: a clone made before the run gives the identical "
                                      "result");
        check(same_result(&r4, solo), "clone: a clone of a model that has run gives the "
                                      "identical result");
        free(r3.rows);
        free(r4.rows);
    }
    cst_free(early);
    cst_free(late);

    /* a clone carries the setup, not the run state */
    cst_model *c = cst_clone_setup(m);
    int n_c = 0;
    check(c && isnan(cst_get_time(c)) && cst_run(c, 1.0, 0.1, r1.rows, 100, &n_c) == CST_E_STATE,
          "clone: the clone starts uninitialised (cst_run refused until cst_initialize)");
    cst_free(c);

    /* thermal-step has input tables: the clone must carry them */
    cst_model *t = make_scenario(THERMAL_STEP, 0.0);
    cst_model *tc = cst_clone_setup(t);
    result a, b;
    run_model(t, &SCENARIOS[THERMAL_STEP], &a);
    run_model(tc, &SCENARIOS[THERMAL_STEP], &b);
    check(a.rc == 0 && same_result(&a, &b),
          "clone: thermal-step clone (input tables, HTC table) gives the identical result");
    free(a.rows);
    free(b.rows);
    cst_free(t);
    cst_free(tc);

    free(r1.rows);
    free(r2.rows);
    cst_free(m);
}

/* Initialising must not change the parameters a user has set: a viscous drag
 * of NaN ("compute from the oil data") should stay NaN, and changing the oil
 * afterwards should change the drag of the next run. */
static void test_initialize_keeps_parameters(void)
{
    const int id = cst_param_index("clutch.viscous_drag");
    cst_model *m = make_scenario(CST_START, 0.0);
    const int oil_before = (cst_features(m) & CST_NEED_OIL) != 0;
    if (cst_initialize(m, 0.0) != 0)
        die("initialize: %s", cst_last_error(m));
    const double after = cst_get_param(m, id);
    note("CST_NEED_OIL in cst_features: %d before cst_initialize, %d after", oil_before,
         (cst_features(m) & CST_NEED_OIL) != 0);
    check(isnan(after),
               "params: clutch.viscous_drag = NaN (from the oil data) is still NaN after "
               "cst_initialize (got %.6g)",
               after);

    /* consequence: a second initialise ignores a change of the oil data */
    set(m, "clutch.oil_viscosity", 2.0 * 68e-6);
    cst_model *fresh = make_scenario(CST_START, 0.0);
    set(fresh, "clutch.oil_viscosity", 2.0 * 68e-6);
    const scenario s = {"short", 10.0, 1.0, 1};
    result a, b;
    run_model(m, &s, &a);
    run_model(fresh, &s, &b);
    if (a.rc == 0 && b.rc == 0 && a.n_rows == b.n_rows) {
        const double *ea = a.rows + (size_t)(a.n_rows - 1) * NOUT;
        const double *eb = b.rows + (size_t)(b.n_rows - 1) * NOUT;
        note("at 10 s: clutch_heat %.9g J re-initialised, %.9g J fresh; tau_clutch %.9g vs "
             "%.9g N*m",
             ea[CST_OUT_CLUTCH_HEAT], eb[CST_OUT_CLUTCH_HEAT], ea[CST_OUT_TAU_CLUTCH],
             eb[CST_OUT_TAU_CLUTCH]);
    }
    check(a.rc == 0 && same_result(&a, &b),
               "params: after a change of clutch.oil_viscosity, re-initialising gives the same "
               "run as a fresh model");
    free(a.rows);
    free(b.rows);
    cst_free(m);
    cst_free(fresh);
}

/* ---- 3. reentrancy: interleaved models and threads ------------------------------- */

/* Advance a model to chunk*k for k = 1, 2, ... (the last chunk ends at t_end)
 * and store cst_get_outputs after each chunk in out[k-1]. */
typedef struct chunked {
    cst_model *m;
    double t_end, chunk;
    int n_chunks, done, rc;
    double *out;
} chunked;

static void chunked_start(chunked *c, int which, double chunk)
{
    c->m = make_scenario(which, 0.0);
    c->t_end = SCENARIOS[which].t_end;
    c->chunk = chunk;
    c->n_chunks = (int)ceil(c->t_end / chunk - 1e-9);
    c->done = 0;
    c->out = xmalloc((size_t)c->n_chunks * NOUT * sizeof(double));
    c->rc = cst_initialize(c->m, 0.0);
}

static double chunk_time(const chunked *c, int k)
{
    return c->chunk * k;
}

/* one chunk; returns 0 once finished */
static int chunked_step(chunked *c)
{
    if (c->rc != 0 || c->done >= c->n_chunks)
        return 0;
    const int k = c->done + 1;
    const double t = k == c->n_chunks ? c->t_end : chunk_time(c, k);
    c->rc = cst_advance(c->m, t);
    if (c->rc == 0)
        c->rc = cst_get_outputs(c->m, c->out + (size_t)c->done * NOUT);
    c->done++;
    return c->rc == 0 && c->done < c->n_chunks;
}

static void chunked_free(chunked *c)
{
    cst_free(c->m);
    free(c->out);
}

static int chunked_same(const chunked *a, const chunked *b)
{
    return a->rc == 0 && b->rc == 0 && a->done == a->n_chunks && a->n_chunks == b->n_chunks &&
           a->done == b->done &&
           memcmp(a->out, b->out, (size_t)a->n_chunks * NOUT * sizeof(double)) == 0;
}

static void test_interleaved(int wa, int wb, double chunk)
{
    chunked a, b, sa, sb;
    chunked_start(&a, wa, chunk);
    chunked_start(&b, wb, chunk);
    /* A to 1 chunk, B to 1 chunk, A to 2 chunks, ... */
    int more_a = 1, more_b = 1;
    while (more_a || more_b) {
        if (more_a)
            more_a = chunked_step(&a);
        if (more_b)
            more_b = chunked_step(&b);
    }
    chunked_start(&sa, wa, chunk);
    while (chunked_step(&sa))
        ;
    chunked_start(&sb, wb, chunk);
    while (chunked_step(&sb))
        ;
    if (a.rc || b.rc)
        note("advance failed: %s / %s", cst_last_error(a.m), cst_last_error(b.m));
    check(chunked_same(&a, &sa),
          "reentrancy: %s interleaved with %s in %g s chunks (%d) equals its solo run bit for "
          "bit",
          SCENARIOS[wa].name, SCENARIOS[wb].name, chunk, a.n_chunks);
    check(chunked_same(&b, &sb),
          "reentrancy: %s interleaved with %s in %g s chunks (%d) equals its solo run bit for "
          "bit",
          SCENARIOS[wb].name, SCENARIOS[wa].name, chunk, b.n_chunks);
    cst_summary x, y;
    check(cst_get_summary(a.m, &x) == 0 && cst_get_summary(sa.m, &y) == 0 &&
              memcmp(&x, &y, sizeof x) == 0,
          "reentrancy: %s summary after interleaving equals the solo summary bit for bit",
          SCENARIOS[wa].name);
    chunked_free(&a);
    chunked_free(&b);
    chunked_free(&sa);
    chunked_free(&sb);
}

/* Chunked cst_advance must reach the same end state as one cst_run (not bit
 * for bit: the chunk ends are extra step boundaries). */
static void test_chunked_vs_run(const result *solo)
{
    chunked c;
    chunked_start(&c, GEAR_RAMP, 1.0);
    while (chunked_step(&c))
        ;
    const double *end = c.out + (size_t)(c.n_chunks - 1) * NOUT;
    const double *ref = solo[GEAR_RAMP].rows + (size_t)(solo[GEAR_RAMP].n_rows - 1) * NOUT;
    double worst = 0.0;
    const int keys[] = {CST_OUT_OMEGA_SUN, CST_OUT_OMEGA_CARRIER, CST_OUT_DISC_TEMPERATURE,
                        CST_OUT_CLUTCH_HEAT, CST_OUT_INPUT_WORK, CST_OUT_LOAD_WORK};
    for (size_t i = 0; i < sizeof keys / sizeof keys[0]; i++)
        worst = fmax(worst, fabs(end[keys[i]] - ref[keys[i]]) / fmax(fabs(ref[keys[i]]), 1.0));
    check(c.rc == 0 && end[CST_OUT_TIME] == 60.0 && worst < 1e-4,
          "advance: gear-ramp in 1 s chunks of cst_advance ends where cst_run ends (worst "
          "relative difference %.2e)",
          worst);
    chunked_free(&c);
}

typedef struct job {
    int which, repeats;
    const result *expect;
    pthread_barrier_t *barrier;
    int same;
} job;

static void *thread_main(void *arg)
{
    job *j = arg;
    pthread_barrier_wait(j->barrier);
    j->same = 1;
    for (int i = 0; i < j->repeats; i++) {
        result r;
        run_scenario(j->which, &r);
        if (!same_result(&r, j->expect))
            j->same = 0;
        free(r.rows);
    }
    return NULL;
}

static void test_threads(const result *solo)
{
    enum { N_THREADS = 4, REPEATS = 3 };
    const int which[N_THREADS] = {CST_START, CST_START, GEAR_RAMP, THERMAL_STEP};
    pthread_t tid[N_THREADS];
    job jobs[N_THREADS];
    pthread_barrier_t barrier;
    pthread_barrier_init(&barrier, NULL, N_THREADS);
    int started = 0;
    for (int i = 0; i < N_THREADS; i++) {
        jobs[i] = (job){which[i], REPEATS, &solo[which[i]], &barrier, 0};
        if (pthread_create(&tid[i], NULL, thread_main, &jobs[i]) != 0)
            die("pthread_create failed");
        started++;
    }
    for (int i = 0; i < started; i++)
        pthread_join(tid[i], NULL);
    pthread_barrier_destroy(&barrier);
    for (int i = 0; i < N_THREADS; i++)
        check(jobs[i].same, "threads: thread %d (%s, %d runs beside %d other threads) equals "
                            "the solo run bit for bit",
              i, SCENARIOS[which[i]].name, REPEATS, N_THREADS - 1);
}

/* ---- 3b. batches ------------------------------------------------------------- */

/* A batch of gear-ramp variants (load torque varied, one invalid) against the
 * same variants run one by one. */
enum { BATCH_RUNS = 5 };
static const double BATCH_LOAD[BATCH_RUNS] = {400.0, 350.0, 450.0, 300.0, 420.0};
static const double BATCH_DISCS[BATCH_RUNS] = {12.0, 12.0, -1.0, 12.0, 12.0};

typedef struct batch_job {
    const cst_model *tmpl;
    double results[BATCH_RUNS * CST_NUM_BATCH];
    int status[BATCH_RUNS];
    double series[BATCH_RUNS * 11 * 2];
    char errors[BATCH_RUNS * 128];
    long progress;
    int rc;
} batch_job;

static void run_batch_job(batch_job *j)
{
    const int ids[2] = {cst_param_index("load.torque"), cst_param_index("clutch.separator_discs")};
    const int sids[2] = {CST_OUT_DISC_TEMPERATURE, CST_OUT_OMEGA_RING};
    double values[BATCH_RUNS * 2];
    for (int r = 0; r < BATCH_RUNS; r++) {
        values[2 * r] = BATCH_LOAD[r];
        values[2 * r + 1] = BATCH_DISCS[r];
    }
    j->progress = 0;
    const cst_batch_spec spec = {.tmpl = j->tmpl,
                                 .t0 = 0.0,
                                 .t_end = 60.0,
                                 .n_runs = BATCH_RUNS,
                                 .n_vary = 2,
                                 .param_ids = ids,
                                 .values = values,
                                 .results = j->results,
                                 .status = j->status,
                                 .errors = j->errors,
                                 .err_stride = 128,
                                 .n_series = 2,
                                 .series_ids = sids,
                                 .n_samples = 11,
                                 .series = j->series,
                                 .progress = &j->progress};
    j->rc = cst_batch_run(&spec);
}

static void *batch_thread(void *arg)
{
    run_batch_job(arg);
    return NULL;
}

static void test_batches(void)
{
    cst_model *tmpl = make_scenario(GEAR_RAMP, 0.0);
    batch_job a;
    memset(&a, 0, sizeof a);
    a.tmpl = tmpl;
    run_batch_job(&a);
    check(a.rc == 1 && a.progress == BATCH_RUNS,
          "batch: 5 runs, the one with -1 separator discs fails (returned %d, progress %ld)",
          a.rc, a.progress);
    check(a.status[2] == CST_E_PARAM && isnan(a.results[2 * CST_NUM_BATCH]) &&
              contains(a.errors + 2 * 128, "clutch.separator_discs") && a.errors[0] == '\0',
          "batch: the failed run has CST_E_PARAM, NaN results and its message (\"%s\")",
          a.errors + 2 * 128);

    /* a spec the batch cannot run is refused before any run */
    const int bad_id[1] = {CST_NUM_PARAMS}, sid[1] = {CST_OUT_DISC_TEMPERATURE};
    const double one[1] = {1.0};
    double res[CST_NUM_BATCH], ser[2];
    int st[1];
    long prog = 0;
    cst_batch_spec bad = {.tmpl = tmpl, .t0 = 0.0, .t_end = 1.0, .n_runs = 1, .n_vary = 1,
                          .param_ids = bad_id, .values = one, .results = res, .status = st,
                          .progress = &prog};
    const int out_of_range = cst_batch_run(&bad);
    bad.param_ids = NULL;
    const int no_ids = cst_batch_run(&bad);
    bad.n_vary = 0;
    bad.n_series = 1;
    bad.series_ids = sid;
    bad.series = ser;
    bad.n_samples = 1;
    const int one_sample = cst_batch_run(&bad);
    bad.n_samples = 2;
    bad.t_end = 0.0;
    const int no_time = cst_batch_run(&bad);
    check(cst_batch_run(NULL) == CST_E_PARAM && out_of_range == CST_E_RANGE &&
              no_ids == CST_E_PARAM && one_sample == CST_E_PARAM && no_time == CST_E_PARAM &&
              prog == 0,
          "batch: no spec, a parameter id out of range, missing ids, one sample and no time "
          "are refused before any run");
    int same = 1;
    for (int r = 0; r < BATCH_RUNS; r++) {
        if (a.status[r] != 0)
            continue;
        cst_model *m = make_scenario(GEAR_RAMP, 0.0);
        set(m, "load.torque", BATCH_LOAD[r]);
        double rows[12 * NOUT];
        int n = 0;
        if (cst_initialize(m, 0.0) != 0 || cst_run(m, 60.0, 6.0, rows, 12, &n) != 0) {
            same = 0;
        } else {
            cst_summary s;
            cst_get_summary(m, &s);
            const double *res = a.results + (size_t)r * CST_NUM_BATCH;
            same &= res[CST_BATCH_PEAK_DISC_TEMPERATURE] == s.peak_disc_temperature &&
                    res[CST_BATCH_CLUTCH_HEAT] == s.clutch_heat &&
                    res[CST_BATCH_LOCKUP_TIME] == s.lockup_time;
            for (int i = 0; i < 11 && i < n; i++)
                same &= a.series[(r * 11 + i) * 2] == rows[i * NOUT + CST_OUT_DISC_TEMPERATURE];
        }
        cst_free(m);
    }
    check(same, "batch: each run equals the same variant run alone, bit for bit (summary and "
                "series)");

    /* the template is shared, read-only, by batches in parallel threads */
    enum { N = 3 };
    pthread_t tid[N];
    batch_job *jobs = xmalloc(N * sizeof *jobs);
    for (int i = 0; i < N; i++) {
        memset(&jobs[i], 0, sizeof jobs[i]);
        jobs[i].tmpl = tmpl;
        if (pthread_create(&tid[i], NULL, batch_thread, &jobs[i]) != 0)
            die("pthread_create failed");
    }
    int all = 1;
    for (int i = 0; i < N; i++) {
        pthread_join(tid[i], NULL);
        all &= jobs[i].rc == a.rc &&
               memcmp(jobs[i].status, a.status, sizeof a.status) == 0 &&
               memcmp(jobs[i].series, a.series, sizeof a.series) == 0;
        for (int k = 0; k < BATCH_RUNS * CST_NUM_BATCH; k++)
            all &= (isnan(jobs[i].results[k]) && isnan(a.results[k])) ||
                   jobs[i].results[k] == a.results[k];
    }
    check(all, "batch: %d batches on one template in parallel threads equal the serial batch",
          N);
    free(jobs);
    cst_free(tmpl);
}

/* ---- main ---------------------------------------------------------------------- */

/* ---- the elastic belt ------------------------------------------------------ */

/* belt-3km with 20 elements per strand, on the cst-start drive */
static cst_model *make_belt(int elements)
{
    cst_model *m = make_scenario(CST_START, 0.0);
    set(m, "load.model", CST_LOAD_BELT);
    set(m, "belt.elements", elements);
    set(m, "belt.length", 3000.0);
    set(m, "belt.lift", 15.0);
    set(m, "belt.pulley_radius", 0.5);
    set(m, "belt.mass_per_metre", 40.0);
    set(m, "belt.load_per_metre", 112.0);
    set(m, "belt.carry_idler_mass", 20.0);
    set(m, "belt.return_idler_mass", 7.0);
    set(m, "belt.length_coefficient", 1.05);
    set(m, "belt.breakaway_factor", 1.3);
    set(m, "belt.ea", 214e6);
    set(m, "belt.takeup_force", 140e3);
    set(m, "belt.takeup_mass", 2000.0);
    set(m, "belt.wrap_angle", 420.0 * CST_PI / 180.0);
    set(m, "belt.drive_pulley_inertia", 1200.0);
    set(m, "belt.tail_pulley_inertia", 400.0);
    set(m, "belt.drives", 2.0);
    return m;
}

static void test_belt(void)
{
    const int n_el = 20, cap = 402;
    cst_model *m = make_belt(n_el);
    int rows_n = 0, nb, kc, lo, up;
    const int rc = cst_initialize(m, 0.0);
    check(rc == 0, "belt: the elastic belt initialises (%s)", rc ? cst_last_error(m) : "");
    if (rc) {
        cst_free(m);
        return;
    }
    const int np = cst_belt_profile_size(m), width = CST_NUM_BELT_OUTPUTS + 2 * np;
    double *rows = malloc((size_t)cap * CST_NUM_OUTPUTS * sizeof(double));
    double *belt = malloc((size_t)cap * (size_t)width * sizeof(double));
    if (!rows || !belt)
        die("out of memory");
    cst_belt_set_rows(m, belt, cap);
    const int rr = cst_run(m, 40.0, 0.1, rows, cap, &rows_n);
    check(rr == 0 && rows_n == 401 && np == 2 * n_el,
          "belt: 40 s run with %d belt rows of %d tensions and speeds (%s)", rows_n, np,
          rr ? cst_last_error(m) : "");
    cst_jacobian_structure(m, &nb, &kc, &lo, &up);
    check(nb == 8 && kc == 4 && lo == 5 && up == 5,
          "belt: bordered band of the iteration matrix (border %d, coupling %d, %d/%d)", nb, kc,
          lo, up);
    const double *last = belt + (size_t)(rows_n - 1) * (size_t)width;
    check(last[CST_BELT_T1] == last[CST_NUM_BELT_OUTPUTS + np - 1] &&
              last[CST_BELT_T2] == last[CST_NUM_BELT_OUTPUTS],
          "belt: T1 and T2 are the tensions next to the drive pulley in the profile");
    cst_summary s;
    cst_get_summary(m, &s);
    const double *first = belt;
    double absorbed = 2.0 * (s.clutch_heat + s.kinetic_energy_end - s.kinetic_energy_start);
    const int terms[] = {CST_BELT_BELT_KINETIC_ENERGY, CST_BELT_STRAIN_ENERGY,
                         CST_BELT_TAKEUP_ENERGY,       CST_BELT_RESISTANCE_WORK,
                         CST_BELT_DAMPING_WORK,        CST_BELT_TAKEUP_FRICTION_WORK};
    for (size_t k = 0; k < sizeof terms / sizeof terms[0]; k++)
        absorbed += last[terms[k]] - first[terms[k]];
    const double resid = (2.0 * s.input_work - absorbed) / (2.0 * s.input_work);
    check(fabs(resid) < 1e-6, "belt: energy balance of the belt and both drives (%.2g)", resid);
    /* the same run again on a clone: the same numbers (no state outside the model) */
    cst_model *c = cst_clone_setup(m);
    double *belt2 = malloc((size_t)cap * (size_t)width * sizeof(double));
    if (!c || !belt2)
        die("out of memory");
    int rows2 = 0;
    cst_initialize(c, 0.0);
    cst_belt_set_rows(c, belt2, cap);
    cst_run(c, 40.0, 0.1, rows, cap, &rows2);
    check(rows2 == rows_n && memcmp(belt, belt2, (size_t)rows_n * (size_t)width * sizeof(double)) == 0,
          "belt: a clone gives the same belt rows bit for bit");
    free(belt2);
    cst_free(c);
    free(rows);
    free(belt);
    cst_free(m);
}

/* The belt's analytic Jacobian (belt_band_jacobian) against central differences
 * of belt_rhs, at a state with node speeds in every regime of the resistance
 * (at rest, within the creep speed, within the static excess, running, backwards),
 * for 1, 2 and 7 elements, with and without the gravity take-up. */
static void test_belt_jacobian(void)
{
    const int ml = BELT_BAND_LOWER, mu = BELT_BAND_UPPER, wd = ml + mu + 1;
    const double speeds[] = {0.0, 5e-5, -3e-4, 2e-3, 0.05, 1.3, -0.4, 4.9};
    double worst = 0.0, perr = 0.0;
    int cases = 0, head_ok = 1;
    for (int el = 1; el <= 7; el += el == 1 ? 1 : 5) {
        for (int grav = 0; grav < 2; grav++) {
            cst_model *m = make_belt(el);
            set(m, "belt.takeup", grav ? CST_TAKEUP_GRAVITY : CST_TAKEUP_FIXED);
            set(m, "belt.takeup_friction", 3e3);
            set(m, "belt.speed_resistance", 2e3);
            if (cst_initialize(m, 0.0) != 0)
                die(cst_last_error(m));
            const belt_line *b = &m->belt;
            const int nb = belt_state_count(b);
            double *y = calloc((size_t)nb, sizeof(double));
            double *f1 = calloc((size_t)nb, sizeof(double));
            double *f2 = calloc((size_t)nb, sizeof(double));
            double *bj = calloc((size_t)nb * (size_t)wd, sizeof(double));
            double *T = calloc((size_t)(2 * el), sizeof(double));
            if (!y || !f1 || !f2 || !bj || !T)
                die("out of memory");
            for (int i = 0; i < nb; i++) /* elongations near the working tension, speeds mixed */
                y[i] = (i % 4) < 2 && i < 4 * el - 2 ? (1.0 + 0.1 * i) * 1e5 / b->k
                                                    : speeds[i % 8];
            const double v_head = 0.7;
            double head[BELT_COUPLING];
            belt_band_jacobian(b, y, bj, ml, mu, head);
            /* the gradients of the powers (the quadratures' rows) */
            double *gp = calloc((size_t)(3 * nb), sizeof(double)), ghead[3];
            if (!gp)
                die("out of memory");
            double *const g3[3] = {gp, gp + nb, gp + 2 * nb};
            belt_power_gradients(b, y, v_head, g3, ghead);
            belt_forces bf, bf1;
            double err = 0.0;
            for (int j = -1; j < nb; j++) { /* j = -1: the head node's speed */
                const int elong = j >= 0 && (j % 4) < 2 && j < 4 * el - 2;
                const double x = j < 0 ? v_head : y[j];
                const double d = elong ? 1e-6 * fabs(x) + 1e-12 : 1e-9;
                if (j >= 0)
                    y[j] = x + d;
                belt_rhs(b, y, j < 0 ? v_head + d : v_head, NULL, f1, T, T + el, &bf1);
                if (j >= 0)
                    y[j] = x - d;
                belt_rhs(b, y, j < 0 ? v_head - d : v_head, NULL, f2, T, T + el, &bf);
                if (j >= 0)
                    y[j] = x;
                const double p1[3] = {bf1.p_res, bf1.p_damp, bf1.p_fric};
                const double p2[3] = {bf.p_res, bf.p_damp, bf.p_fric};
                for (int q = 0; q < 3; q++) {
                    const double pd = (p1[q] - p2[q]) / (2.0 * d);
                    const double an = j < 0 ? ghead[q] : g3[q][j];
                    /* a power sums all nodes: the difference's rounding, a few eps |p| / d,
                     * is the difference quotient's own error and is allowed for */
                    const double round = 4.0 * DBL_EPSILON * fmax(fabs(p1[q]), fabs(p2[q])) / d;
                    perr = fmax(perr, fmax(0.0, fabs(pd - an) - round) / (1.0 + fabs(pd)));
                }
                for (int i = 0; i < nb; i++) {
                    const double fd = (f1[i] - f2[i]) / (2.0 * d);
                    double an = 0.0;
                    if (j < 0)
                        an = i < BELT_COUPLING ? head[i] : 0.0;
                    else if (j - i >= -ml && j - i <= mu)
                        an = bj[i * wd + j - i + ml];
                    err = fmax(err, fabs(fd - an) / (1.0 + fabs(fd)));
                    if (j < 0 && i >= BELT_COUPLING && fd != 0.0)
                        head_ok = 0;
                }
            }
            worst = fmax(worst, err);
            cases++;
            free(gp);
            free(y);
            free(f1);
            free(f2);
            free(bj);
            free(T);
            cst_free(m);
        }
    }
    /* central differences: truncation ~ d^2 f''' / 6, rounding ~ eps f / d; with the
     * speeds' d = 1e-9 m/s against the tanh's creep speed of 1e-4 m/s and the
     * elongations' 1e-6 relative, both far below 1e-5 of (1 + |entry|) */
    check(worst < 1e-5 && head_ok,
          "belt: the analytic Jacobian matches central differences of the rates (%d belts, "
          "worst %.1e)",
          cases, worst);
    /* the same for the powers' gradients, the quadratures' rows (belt_power_gradients) */
    check(perr < 1e-5,
          "belt: the powers' gradients match central differences of p_res, p_damp and "
          "p_fric (worst %.1e beyond the differences' rounding)",
          perr);
}

/* A tail drive on the belt: a second model attached as a follower, run with its
 * master; its rows, its summary, the energy balance of the belt and all three drives,
 * a re-run of the same pair bit for bit, and the refusals. */
static void test_drives(void)
{
    const int cap = 802;
    cst_model *m = make_belt(10), *f = make_belt(10);
    set(f, "drive.position", CST_DRIVE_TAIL);
    set(f, "drive.share", 0.5);
    check(cst_add_drive(m, f) == 0, "drives: a follower attaches (%s)", cst_last_error(m));
    check(cst_add_drive(m, m) != 0 && cst_add_drive(f, m) != 0,
          "drives: a model is not its own follower, and a follower has none");
    int rc = cst_initialize(m, 0.0);
    check(rc == 0, "drives: master and follower initialise together (%s)",
          rc ? cst_last_error(m) : "");
    check(cst_initialize(f, 0.0) != 0, "drives: a follower alone does not initialise (%s)",
          cst_last_error(f));
    double *rows = malloc((size_t)cap * CST_NUM_OUTPUTS * sizeof(double));
    double *frows = malloc((size_t)cap * CST_NUM_OUTPUTS * sizeof(double));
    double *frows2 = malloc((size_t)cap * CST_NUM_OUTPUTS * sizeof(double));
    double *belt = malloc((size_t)cap * (size_t)(CST_NUM_BELT_OUTPUTS + 40) * sizeof(double));
    if (!rows || !frows || !frows2 || !belt)
        die("out of memory");
    int n = 0;
    rc = rc ? rc : cst_initialize(m, 0.0);
    cst_belt_set_rows(m, belt, cap);
    cst_drive_set_rows(f, frows, cap);
    rc = rc ? rc : cst_run(m, 80.0, 0.1, rows, cap, &n);
    check(rc == 0 && n == 801, "drives: an 80 s run of both (%d rows; %s)", n,
          rc ? cst_last_error(m) : "");
    int finite = 1;
    for (int i = 0; i < n * CST_NUM_OUTPUTS && rc == 0; i++)
        finite &= isfinite(frows[i]) || isnan(rows[i % CST_NUM_OUTPUTS]);
    check(rc == 0 && finite && frows[(size_t)(n - 1) * CST_NUM_OUTPUTS] == 80.0,
          "drives: the follower wrote its rows, to the run's end");
    cst_summary sm, sf;
    cst_get_summary(m, &sm);
    cst_get_summary(f, &sf);
    const double *first = belt, *last = belt + (size_t)(n - 1) * (CST_NUM_BELT_OUTPUTS + 40);
    double absorbed = 2.0 * (sm.clutch_heat + sm.kinetic_energy_end - sm.kinetic_energy_start) +
                      sf.clutch_heat + sf.kinetic_energy_end - sf.kinetic_energy_start;
    const int terms[] = {CST_BELT_BELT_KINETIC_ENERGY, CST_BELT_STRAIN_ENERGY,
                         CST_BELT_TAKEUP_ENERGY,       CST_BELT_RESISTANCE_WORK,
                         CST_BELT_DAMPING_WORK,        CST_BELT_TAKEUP_FRICTION_WORK};
    for (size_t k = 0; k < sizeof terms / sizeof terms[0]; k++)
        absorbed += last[terms[k]] - first[terms[k]];
    const double w_in = 2.0 * sm.input_work + sf.input_work;
    check(rc == 0 && sf.clutch_heat > 0.0 && fabs((w_in - absorbed) / w_in) < 1e-6,
          "drives: energy balance of the belt and the three drives (%.2g; tail heat %.4g J)",
          (w_in - absorbed) / w_in, sf.clutch_heat);
    /* the same pair again: the same rows bit for bit */
    int n2 = 0;
    cst_initialize(m, 0.0);
    cst_drive_set_rows(f, frows2, cap);
    cst_run(m, 80.0, 0.1, rows, cap, &n2);
    check(n2 == n && memcmp(frows, frows2, (size_t)n * CST_NUM_OUTPUTS * sizeof(double)) == 0,
          "drives: a second run of the pair gives the follower's rows bit for bit");
    size_t size = cst_state_size(m);
    void *buf = malloc(size + 1);
    check(buf && cst_state_save(m, buf, size) != 0 && cst_state_restore(m, buf, size) != 0,
          "drives: no saved states of several drives");
    free(buf);
    double g[4 * 9];
    check(cst_get_event_indicators(m, g) != 0, "drives: no model exchange of several drives");
    cst_run_end(m);
    check(cst_run_begin(m, 100.0, 0.1, rows, cap) != 0, "drives: no run in pieces (%s)",
          cst_last_error(m));
    free(rows);
    free(frows);
    free(frows2);
    free(belt);
    cst_free(m);
    cst_free(f);
    /* a rigid belt is refused by name */
    m = make_belt(0);
    f = make_belt(0);
    set(f, "drive.position", CST_DRIVE_TAIL);
    cst_add_drive(m, f);
    rc = cst_initialize(m, 0.0);
    check(rc != 0 && strstr(cst_last_error(m), "belt.elements"),
          "drives: several drives need the elastic belt (%s)", cst_last_error(m));
    cst_free(m);
    cst_free(f);
}

/* ---- the solver's dense output and solves --------------------------------------- */

/* a reproducible uniform number in [0, 1) */
static double uniform(unsigned long long *s)
{
    *s = *s * 6364136223846793005ull + 1442695040888963407ull;
    return (double)(*s >> 11) * (1.0 / 9007199254740992.0);
}

/* ros_dense_one (the damage integrals) and ros_dense_leading (the HTC history's
 * samples) give ros_dense's values bit for bit, on the last piece of a run of
 * cst-start and at its ends. */
static void test_dense_parts(void)
{
    cst_model *m = make_scenario(CST_START, 0.0);
    result r;
    run_model(m, &SCENARIOS[CST_START], &r);
    const ros_work *w = m->w;
    const int n = w->n;
    double *full = xmalloc((size_t)n * sizeof(double)), *part = xmalloc((size_t)n * sizeof(double));
    int wrong = 0, points = 0;
    for (int q = 0; q <= 8; q++) {
        const double t = w->t_step0 + w->h_step * q / 8.0;
        ros_dense(w, t, full);
        for (int i = 0; i < n; i++)
            part[i] = -1.0;
        ros_dense_leading(w, t, w->n_dyn, part);
        for (int i = 0; i < n; i++) {
            const double one = ros_dense_one(w, t, i);
            wrong += memcmp(&one, &full[i], sizeof one) != 0;
            wrong += i < w->n_dyn ? memcmp(&part[i], &full[i], sizeof one) != 0 : part[i] != -1.0;
        }
        points++;
    }
    check(r.rc == 0 && w->h_step > 0.0 && w->n_dyn < n && wrong == 0,
          "dense output: one state, and the %d leading of %d, bit for bit ros_dense's at %d "
          "points of the last piece (%d values differ)",
          w->n_dyn, n, points, wrong);
    free(full);
    free(part);
    free(r.rows);
    cst_free(m);
}

/* lu_solve_nonzeros, over the nonzeros lu_nonzeros finds, gives lu_solve's
 * values (a zero's sign aside): random matrices of 1 to 9 rows with exact zeros
 * (whole rows and columns of them, as the model's iteration matrix has), pivoting,
 * entries that cancel in the factorisation, and right-hand sides with zeros. */
static void test_lu_nonzeros(void)
{
    enum { NMAX = 9 };
    unsigned long long seed = 777;
    int wrong = 0, systems = 0, skipped = 0;
    for (int trial = 0; trial < 3000; trial++) {
        const int n = 1 + trial % NMAX;
        double a[NMAX * NMAX], lu[NMAX * NMAX], b[NMAX], x[NMAX], xs[NMAX];
        int piv[NMAX], nz[NMAX * NMAX], l[NMAX + 1], u[NMAX + 1];
        const double fill = 0.15 + 0.7 * uniform(&seed);
        for (int i = 0; i < n * n; i++)
            a[i] = uniform(&seed) < fill ? 4.0 * uniform(&seed) - 2.0 : 0.0;
        if (n > 2 && trial % 3 == 0) /* a copy of row 0's first entries: cancellation */
            for (int j = 0; j < n / 2; j++)
                a[n + j] = a[j];
        for (int i = 0; i < n; i++)
            a[i * n + i] += 3.0; /* the shifted identity of W */
        memcpy(lu, a, sizeof(double) * (size_t)(n * n));
        if (lu_factor(n, lu, piv) != 0)
            continue;
        skipped += n * (n - 1) - lu_nonzeros(n, lu, nz, l, u);
        for (int rep = 0; rep < 3; rep++) {
            for (int i = 0; i < n; i++)
                b[i] = uniform(&seed) < 0.3 ? 0.0 : 10.0 * uniform(&seed) - 5.0;
            memcpy(x, b, sizeof(double) * (size_t)n);
            memcpy(xs, b, sizeof(double) * (size_t)n);
            lu_solve(n, lu, piv, x);
            lu_solve_nonzeros(n, lu, piv, nz, l, u, xs);
            for (int i = 0; i < n; i++)
                wrong += !(x[i] == xs[i]);
            systems++;
        }
    }
    check(wrong == 0 && systems > 8000 && skipped > 10000,
          "lu: the solve over the nonzeros gives lu_solve's values (%d of %d systems' entries "
          "differ; %d zeros left out)",
          wrong, systems, skipped);
}

/* ---- the HTC delay's history ---------------------------------------------------- */

/* history_eval as it was before it hunted from its last sample: a bisection of
 * the whole history, the reference of test_history_hunt. */
static double history_bisected(const htc_history *h, double t, int right)
{
#define REF_T(i) h->t[(h->start + (i)) % h->cap]
#define REF_V(i) h->v[(h->start + (i)) % h->cap]
    const int n = h->count;
    if (n == 0)
        return NAN;
    if (t <= REF_T(0))
        return REF_V(0);
    if (t >= REF_T(n - 1))
        return REF_V(n - 1);
    const double tol = 1e-9 * (1.0 + fabs(t));
    int lo = 0, hi = n - 1;
    while (lo < hi) {
        const int mid = (lo + hi + 1) / 2;
        const double tm = REF_T(mid);
        if (right ? (tm <= t + tol) : (tm < t - tol))
            lo = mid;
        else
            hi = mid - 1;
    }
    if (lo >= n - 1)
        return REF_V(n - 1);
    const double t0 = REF_T(lo), t1 = REF_T(lo + 1), v0 = REF_V(lo), v1 = REF_V(lo + 1);
    if (!(t1 > t0))
        return right ? v1 : v0;
    double w = (t - t0) / (t1 - t0);
    w = w < 0.0 ? 0.0 : (w > 1.0 ? 1.0 : w);
    return v0 + w * (v1 - v0);
#undef REF_T
#undef REF_V
}

/* history_eval hunts from the sample it found last: it must give what a bisection
 * of the whole history gives, bit for bit, at and around the samples (within and
 * beyond the tolerance), between them, outside them, at repeated times (the
 * samples of a jump), after the oldest samples are dropped (the ring wrapping
 * round), after a reset, from a hint that is stale or out of range, and without
 * one. */
static void test_history_hunt(void)
{
    enum { CAP = 48 };
    double ts[CAP], vs[CAP];
    int hunt = 0;
    unsigned long long seed = 12345;
    int queries = 0, wrong = 0, wrapped = 0;
    for (int run = 0; run < 6; run++) {
        htc_history h = {CAP, 0, 0, ts, vs, 0.0, run == 5 ? NULL : &hunt};
        const double t0 = run < 3 ? 0.0 : 1e3 * run; /* the tolerance grows with t */
        history_reset(&h, run % 2 ? 1e-3 : 0.0);
        double t = t0;
        for (int k = 0; k < 600; k++) {
            const double u = uniform(&seed);
            const int jump = u < 0.1; /* a forced sample at the time of the last */
            if (!jump)
                t += u < 0.2 ? 3e-10 * (1.0 + fabs(t)) : 0.05 * uniform(&seed);
            if (history_append(&h, t, 100.0 * uniform(&seed), t - 0.5, jump) != 0)
                die("history: buffer full in test_history_hunt");
            wrapped |= h.start + h.count > CAP;
            if (run == 2 && k == 300)
                history_reset(&h, 0.0);
            if (h.count == 0)
                continue;
            if (h.hunt && k % 50 == 7)
                *h.hunt = k % 100 == 7 ? -3 : 10 * CAP; /* a hint out of range */
            const double first = ts[h.start], last = ts[(h.start + h.count - 1) % CAP];
            for (int q = 0; q < 12; q++) {
                const double tol = 1e-9 * (1.0 + fabs(t));
                const double near[5] = {0.0, 0.5 * tol, -0.5 * tol, 2.0 * tol, -2.0 * tol};
                const int i = (int)(uniform(&seed) * h.count);
                double tq = q < 5 ? ts[(h.start + i) % CAP] + near[q]
                                  : first - 0.01 + (last - first + 0.02) * uniform(&seed);
                if (q == 11) /* the queries of a step: a stretch near the newest */
                    tq = last - 0.2 * uniform(&seed);
                for (int right = 0; right < 2; right++) {
                    const double a = history_eval(&h, tq, right);
                    const double b = history_bisected(&h, tq, right);
                    queries++;
                    wrong += memcmp(&a, &b, sizeof a) != 0;
                }
            }
        }
    }
    check(wrong == 0 && wrapped && queries > 40000,
          "history: hunting from the last sample gives the bisection's value bit for bit "
          "(%d of %d queries differ; ring wrapped: %d)",
          wrong, queries, wrapped);
}

int main(void)
{
    result solo[N_SCENARIOS];
    for (int w = 0; w < N_SCENARIOS; w++)
        test_scenario(w, &solo[w]);
    test_scenario_events(solo);
    test_table_edge(solo);

    test_reuse_and_clone(solo);
    test_initialize_keeps_parameters();

    test_interleaved(CST_START, CST_START, 1.0);
    test_interleaved(GEAR_RAMP, GEAR_RAMP, 0.7);
    test_interleaved(CST_START, THERMAL_STEP, 1.0);
    test_interleaved(GEAR_RAMP, CST_START, 2.5);
    test_chunked_vs_run(solo);
    test_threads(solo);
    test_batches();

    test_api_tables();
    test_enum_words();
    test_motor_curve();
    test_tunable();
    test_derived();
    test_not_initialized();
    test_rows();
    test_run_pieces(solo);
    test_stop_request();
    test_invalid_param("gearbox.sun_inertia", -6.0, "gearbox.sun_inertia", "negative inertia");
    test_invalid_param("clutch.inner_radius", 0.42, "clutch.inner_radius",
                       "inner radius = outer radius");
    test_invalid_param("clutch.inner_radius", 0.5, "clutch.inner_radius",
                       "inner radius > outer radius");
    test_several_faults();
    test_signals(&solo[THERMAL_STEP]);
    test_nonfinite();
    test_belt();
    test_belt_jacobian();
    test_drives();
    test_dense_parts();
    test_history_hunt();
    test_lu_nonzeros();

    for (int w = 0; w < N_SCENARIOS; w++)
        free(solo[w].rows);
    return test_summary();
}

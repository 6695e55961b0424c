/*
 * Batches: many variants of one set-up model, run one after the other with no
 * caller code between runs.  A batch works on its own copy of the template,
 * so batches of the same template can run in parallel threads (the Python
 * side hands out chunks of a study to a thread or process pool).
 */
#include <math.h>

#include "internal.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct channel {
    const char *name, *unit;
} channel;

static const channel BATCH[CST_NUM_BATCH] = {
#define CST_BATCH(id, name, unit, desc) {name, unit},
#include "cstsim_batch.def"
#undef CST_BATCH
};

int cst_batch_count(void) { return CST_NUM_BATCH; }

const char *cst_batch_name(int id)
{
    return id >= 0 && id < CST_NUM_BATCH ? BATCH[id].name : NULL;
}

const char *cst_batch_unit(int id)
{
    return id >= 0 && id < CST_NUM_BATCH ? BATCH[id].unit : NULL;
}

static void fill_results(const cst_model *m, double *r)
{
    cst_summary s;
    cst_stats st;
    cst_get_summary(m, &s);
    cst_get_stats(m, &st);
    r[CST_BATCH_PEAK_DISC_TEMPERATURE] = s.peak_disc_temperature;
    r[CST_BATCH_TIME_OF_PEAK] = s.time_of_peak;
    r[CST_BATCH_CLUTCH_HEAT] = s.clutch_heat;
    r[CST_BATCH_LOCKUP_TIME] = s.lockup_time;
    r[CST_BATCH_BREAKAWAY_TIME] = s.breakaway_time;
    r[CST_BATCH_FINAL_DISC_TEMPERATURE] = m->w->y[m->ix_T]; /* the state itself */
    r[CST_BATCH_COOLING_HEAT] = s.cooling_heat;
    r[CST_BATCH_INPUT_WORK] = s.input_work;
    r[CST_BATCH_LOAD_WORK] = s.load_work;
    r[CST_BATCH_KINETIC_ENERGY_CHANGE] = s.kinetic_energy_end - s.kinetic_energy_start;
    r[CST_BATCH_STEPS] = (double)st.steps;
    r[CST_BATCH_RHS_EVALUATIONS] = (double)st.rhs_evals;
    r[CST_BATCH_PEAK_OIL_OUTLET_TEMPERATURE] = s.peak_outlet_temperature;
    r[CST_BATCH_PEAK_SUMP_TEMPERATURE] = s.peak_sump_temperature;
    r[CST_BATCH_PEAK_MOTOR_CURRENT] = s.peak_motor_current;
    r[CST_BATCH_OXIDATION_INDEX] = s.oxidation_index;
    r[CST_BATCH_TIME_ABOVE_LIMIT] = s.time_above_limit;
    const double *b = m->belt_sum; /* NaN without a belt (model_belt_start) */
    r[CST_BATCH_PEAK_BELT_TENSION] = b[CST_BS_PEAK_TENSION];
    r[CST_BATCH_MIN_BELT_TENSION] = fmin(b[CST_BS_MIN_TENSION_CARRY], b[CST_BS_MIN_TENSION_RETURN]);
    r[CST_BATCH_MIN_SLIP_MARGIN] = b[CST_BS_MIN_SLIP_MARGIN];
    r[CST_BATCH_MESH_HEAT] = s.mesh_heat;
}

int cst_batch_results(const cst_model *m, double *out)
{
    if (!m || !out)
        return CST_E_PARAM;
    if (!m->initialized)
        return CST_E_STATE;
    fill_results(m, out);
    return 0;
}

/* A spec the batch can run: sizes, ids and the buffers they need. */
static int check_spec(const cst_batch_spec *b)
{
    if (!b || !b->tmpl || b->n_runs < 0 || b->n_vary < 0 || b->n_series < 0 ||
        !(b->t_end > b->t0))
        return CST_E_PARAM;
    if (b->n_runs > 0 && (!b->results || !b->status || (b->n_vary > 0 && !b->values)))
        return CST_E_PARAM;
    if (b->n_series > 0 && (b->n_samples < 2 || !b->series_ids || (b->n_runs > 0 && !b->series)))
        return CST_E_PARAM;
    if (b->n_vary > 0 && !b->param_ids)
        return CST_E_PARAM;
    for (int j = 0; j < b->n_vary; j++)
        if (b->param_ids[j] < 0 || b->param_ids[j] >= CST_NUM_PARAMS)
            return CST_E_RANGE;
    for (int c = 0; c < b->n_series; c++)
        if (b->series_ids[c] < 0 || b->series_ids[c] >= CST_NUM_OUTPUTS)
            return CST_E_RANGE;
    return 0;
}

/* What run r leaves: its results (NaN if it failed), status, message and
 * sampled series, from its output rows (got of them). */
static void store_run(const cst_batch_spec *b, int r, cst_model *m, int rc, const double *rows,
                      int got)
{
    double *res = b->results + (size_t)r * CST_NUM_BATCH;
    if (rc == 0) {
        fill_results(m, res);
    } else {
        for (int k = 0; k < CST_NUM_BATCH; k++)
            res[k] = NAN;
    }
    b->status[r] = rc;
    if (b->errors && b->err_stride > 0) {
        char *e = b->errors + (size_t)r * (size_t)b->err_stride;
        snprintf(e, (size_t)b->err_stride, "%s", rc == 0 ? "" : cst_last_error(m));
    }
    if (b->n_series > 0) {
        const int ns = b->n_series;
        double *s = b->series + (size_t)r * (size_t)b->n_samples * (size_t)ns;
        for (int i = 0; i < b->n_samples; i++)
            for (int c = 0; c < ns; c++)
                s[(size_t)i * ns + c] =
                    (rc == 0 && i < got) ? rows[(size_t)i * CST_NUM_OUTPUTS + b->series_ids[c]]
                                         : NAN;
    }
}

int cst_batch_run(const cst_batch_spec *b)
{
    int rc = check_spec(b);
    if (rc)
        return rc;
    cst_model *m = cst_clone_setup(b->tmpl);
    const int n_rows = b->n_series > 0 ? b->n_samples : 2;
    double *rows = malloc((size_t)(n_rows + 1) * CST_NUM_OUTPUTS * sizeof(double));
    if (!m || !rows) {
        cst_free(m);
        free(rows);
        return CST_E_MEMORY;
    }
    const double dt = (b->t_end - b->t0) / (n_rows - 1);
    int failed = 0;
    for (int r = 0; r < b->n_runs; r++) {
        memcpy(m->p, b->tmpl->p, sizeof m->p);
        for (int j = 0; j < b->n_vary; j++)
            m->p[b->param_ids[j]] = b->values[(size_t)r * (size_t)b->n_vary + (size_t)j];
        int got = 0;
        rc = cst_initialize(m, b->t0);
        if (rc == 0)
            rc = cst_run(m, b->t_end, dt, rows, n_rows + 1, &got);
        failed += rc != 0;
        store_run(b, r, m, rc, rows, got);
        if (b->progress)
            (*b->progress)++;
        if (rc == CST_E_STOPPED) { /* the rest of the batch is not run */
            failed = CST_E_STOPPED;
            break;
        }
    }
    free(rows);
    cst_free(m);
    return failed;
}

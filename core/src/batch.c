/*
 * Batches: many variants of one set-up model, run one after the other with no
 * caller code between runs.  A batch works on its own copy of the template,
 * so batches of the same template can run in parallel threads (the Python
 * side hands out chunks of a study to a thread or process pool).
 */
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
}

int cst_batch_run(const cst_model *tmpl, double t0, double t_end, int n_runs, int n_vary,
                  const int *param_ids, const double *values, double *results, int *status,
                  char *errors, int err_stride, int n_series, const int *series_ids,
                  int n_samples, double *series, volatile long *progress)
{
    if (n_runs < 0 || n_vary < 0 || n_series < 0 || !(t_end > t0))
        return CST_E_PARAM;
    if (n_series > 0 && n_samples < 2)
        return CST_E_PARAM;
    for (int j = 0; j < n_vary; j++)
        if (param_ids[j] < 0 || param_ids[j] >= CST_NUM_PARAMS)
            return CST_E_RANGE;
    for (int c = 0; c < n_series; c++)
        if (series_ids[c] < 0 || series_ids[c] >= CST_NUM_OUTPUTS)
            return CST_E_RANGE;
    cst_model *m = cst_clone_setup(tmpl);
    const int n_rows = n_series > 0 ? n_samples : 2;
    double *rows = malloc((size_t)(n_rows + 1) * CST_NUM_OUTPUTS * sizeof(double));
    if (!m || !rows) {
        cst_free(m);
        free(rows);
        return CST_E_MEMORY;
    }
    const double dt = (t_end - t0) / (n_rows - 1);
    int failed = 0;
    for (int r = 0; r < n_runs; r++) {
        memcpy(m->p, tmpl->p, sizeof m->p);
        for (int j = 0; j < n_vary; j++)
            m->p[param_ids[j]] = values[(size_t)r * (size_t)n_vary + (size_t)j];
        int got = 0;
        int rc = cst_initialize(m, t0);
        if (rc == 0)
            rc = cst_run(m, t_end, dt, rows, n_rows + 1, &got);
        double *res = results + (size_t)r * CST_NUM_BATCH;
        if (rc == 0) {
            fill_results(m, res);
        } else {
            for (int k = 0; k < CST_NUM_BATCH; k++)
                res[k] = NAN;
            failed++;
        }
        status[r] = rc;
        if (errors && err_stride > 0) {
            char *e = errors + (size_t)r * (size_t)err_stride;
            snprintf(e, (size_t)err_stride, "%s", rc == 0 ? "" : cst_last_error(m));
        }
        if (n_series > 0) {
            double *s = series + (size_t)r * (size_t)n_samples * (size_t)n_series;
            for (int i = 0; i < n_samples; i++)
                for (int c = 0; c < n_series; c++)
                    s[(size_t)i * n_series + c] =
                        (rc == 0 && i < got) ? rows[(size_t)i * CST_NUM_OUTPUTS + series_ids[c]]
                                             : NAN;
        }
        if (progress)
            (*progress)++;
    }
    free(rows);
    cst_free(m);
    return failed;
}

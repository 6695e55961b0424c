/*
 * Entry points for an importer that drives the model itself (FMI Model
 * Exchange) or steps it with inputs between steps (co-simulation): the
 * continuous state, derivatives and event indicators at the current time,
 * event mode, inputs set in place, and parameters tuned during a run.
 */
#include "internal.h"

#include <float.h>
#include <stdlib.h>
#include <string.h>

/* model exchange and saved states take one drive: the master's callbacks in
 * drives.c are not behind these entry points */
static int several_drives(cst_model *m)
{
    return m->n_drives > 0 || m->host
               ? set_error(m, CST_E_STATE, "several drives on one belt have no model exchange")
               : 0;
}

/* ---- continuous state ------------------------------------------------------ */

int cst_state_count(const cst_model *m)
{
    return m->initialized ? m->n : 0;
}

int cst_get_state(const cst_model *m, double *y)
{
    if (!m->initialized)
        return CST_E_STATE;
    memcpy(y, m->w->y, (size_t)m->n * sizeof(double));
    return 0;
}

int cst_eval_derivatives(cst_model *m, double t, const double *y, double *dydt)
{
    if (several_drives(m))
        return CST_E_STATE;
    if (!m->initialized)
        return set_error(m, CST_E_STATE, "cst_eval_derivatives called before cst_initialize");
    const double anchor = m->anchor;
    m->anchor = t;
    const int rc = model_rhs(m, t, y, dydt);
    m->anchor = anchor;
    return rc;
}

int cst_eval_jacobian(cst_model *m, double t, const double *y, double *jac)
{
    if (several_drives(m))
        return CST_E_STATE;
    if (!m->initialized)
        return set_error(m, CST_E_STATE, "cst_eval_jacobian called before cst_initialize");
    if (!model_jacobian_covered(m))
        return set_error(m, CST_E_STATE, "this configuration has no analytic Jacobian "
                                         "(docs/numerics.md)");
    const double anchor = m->anchor;
    m->anchor = t;
    alg a;
    int rc = model_eval(m, t, y, &a);
    if (!rc)
        rc = model_jacobian(m, t, &a, jac);
    m->anchor = anchor;
    return rc;
}

/* ---- Model Exchange ---------------------------------------------------------- */

int cst_event_indicator_count(void)
{
    return N_EV - 1; /* all but EV_TREND, the last */
}

int cst_get_event_indicators(cst_model *m, double *g)
{
    if (several_drives(m))
        return CST_E_STATE;
    if (!m->initialized)
        return set_error(m, CST_E_STATE, "event indicators asked before cst_initialize");
    alg a;
    const int rc = model_eval(m, m->w->t, m->w->y, &a);
    if (rc)
        return rc;
    double all[N_EV];
    model_events_from(m, &a, all);
    /* an importer's root finder takes an indicator that sits at exactly zero
     * for a root at every step: zero, the sign of a mode that holds, is
     * reported as the smallest positive number */
    for (int k = 0; k < N_EV - 1; k++)
        g[k] = all[k] == 0.0 ? DBL_MIN : all[k];
    return 0;
}

int cst_get_derivatives(cst_model *m, double *dydt)
{
    if (several_drives(m))
        return CST_E_STATE;
    if (!m->initialized)
        return set_error(m, CST_E_STATE, "derivatives asked before cst_initialize");
    return model_rhs(m, m->w->t, m->w->y, dydt);
}

int cst_set_time(cst_model *m, double t)
{
    if (!m->initialized)
        return set_error(m, CST_E_STATE, "cst_set_time called before cst_initialize");
    if (!isfinite(t))
        return set_error(m, CST_E_PARAM, "time must be finite (got %g)", t);
    m->w->t = t;
    return 0;
}

int cst_set_state(cst_model *m, const double *y)
{
    if (several_drives(m))
        return CST_E_STATE;
    if (!m->initialized)
        return set_error(m, CST_E_STATE, "cst_set_state called before cst_initialize");
    for (int i = 0; i < m->n; i++)
        if (!isfinite(y[i]))
            return set_error(m, CST_E_NONFINITE, "state %s = %g is not finite",
                             model_state_name(m, i), y[i]);
    memcpy(m->w->y, y, (size_t)m->n * sizeof(double));
    return 0;
}

double cst_next_time_event(cst_model *m)
{
    return m->initialized ? model_next_breakpoint(m, m->w->t) : NAN;
}

int cst_completed_step(cst_model *m)
{
    if (several_drives(m))
        return CST_E_STATE;
    if (!m->initialized)
        return set_error(m, CST_E_STATE, "cst_completed_step called before cst_initialize");
    const double t = m->w->t;
    const double *y = m->w->y;
    const int rc = model_record_htc(m, t, y, 0);
    if (rc)
        return rc;
    model_note_time(m, t);
    model_note_peak(m, t, y[m->ix_T]);
    model_note_damage_at(m, t, y); /* no dense output here: trapezoids (C51, C52) */
    return 0;
}

/* Event mode: switch every mode whose event function has crossed zero, and
 * pass a time breakpoint that has been reached. */
int cst_update_discrete(cst_model *m, int *state_changed)
{
    if (several_drives(m))
        return CST_E_STATE;
    if (!m->initialized)
        return set_error(m, CST_E_STATE, "cst_update_discrete called before cst_initialize");
    const double t = m->w->t;
    double *y = m->w->y;
    double *before = m->scratch;
    memcpy(before, y, (size_t)m->n * sizeof(double));
    int rc;
    const double tol = 1e-10 * (1.0 + fabs(t));
    const double tb = model_next_breakpoint(m, t - 2.0 * tol);
    const int at_breakpoint = fabs(tb - t) <= 2.0 * tol;
    /* reached a breakpoint (to within the importer's rounding): what follows
     * it holds from here on, as if the time were exactly tb */
    m->anchor = at_breakpoint ? dmax(t, tb) : t;
    if (at_breakpoint && (rc = model_on_breakpoint(m, t, y)))
        return rc;
    if ((rc = model_settle_modes(m, t, y, 1)))
        return rc;
    *state_changed = memcmp(before, y, (size_t)m->n * sizeof(double)) != 0;
    return cst_completed_step(m);
}

/* ---- inputs and tunable parameters ---------------------------------------------- */

/* A new input value during a run is a discontinuity at the current time: the
 * modes follow it, and a jump of the table HTC (from h_before) is remembered
 * for the delay. */
static int input_changed(cst_model *m, double h_before)
{
    const double t = m->w->t;
    m->anchor = t;
    int rc = model_settle_modes(m, t, m->w->y, 0);
    if (rc || !m->has_delay)
        return rc;
    alg a;
    if ((rc = model_eval(m, t, m->w->y, &a)))
        return rc;
    if (a.h_now != h_before) { /* a jump: rare, so evaluated again in record_htc */
        model_add_delayed_breakpoint(m, t);
        return model_record_htc(m, t, m->w->y, 1);
    }
    return 0;
}

int cst_set_input(cst_model *m, int signal, double value, int flags)
{
    if (signal < 0 || signal >= CST_NUM_SIGNALS)
        return set_error(m, CST_E_RANGE, "unknown signal id %d", signal);
    if (!isfinite(value))
        return set_error(m, CST_E_PARAM, "input %s = %g is not finite", cst_signal_name(signal),
                         value);
    if (fabs(value) > CST_PLAUSIBLE_MAX)
        return set_error(m, CST_E_PARAM,
                         "input %s = %g is beyond physical plausibility (magnitudes up to %g in "
                         "SI units)", cst_signal_name(signal), value, CST_PLAUSIBLE_MAX);
    cst_signal *s = &m->sig[signal];
    const int was_set = s->n > 0;
    if (m->initialized && !was_set)
        return set_error(m, CST_E_STATE, "input %s must be set before cst_initialize",
                         cst_signal_name(signal));
    if (was_set && s->n == 1 && s->t[0] == -INFINITY && s->v[0] == value)
        return 0; /* unchanged: importers set every input at every step */
    if (!s->t) { /* the first time only: afterwards the value is written in place */
        s->t = malloc(sizeof(double));
        s->v = malloc(sizeof(double));
        if (!s->t || !s->v)
            return set_error(m, CST_E_MEMORY, "out of memory");
    }
    double h_before = NAN;
    const int discontinuity = m->initialized && !(flags & CST_INPUT_SMOOTH);
    if (discontinuity && m->has_delay) {
        alg a;
        const int rc = model_eval(m, m->w->t, m->w->y, &a);
        if (rc)
            return rc;
        h_before = a.h_now;
    }
    s->n = 1;
    s->t[0] = -INFINITY; /* a constant: no breakpoint */
    s->v[0] = value;
    s->interp = CST_INTERP_PREVIOUS;
    return discontinuity ? input_changed(m, h_before) : 0;
}

int cst_tune_param(cst_model *m, int id, double value)
{
    if (!m->initialized)
        return cst_set_param(m, id, value);
    if (!cst_param_tunable(id))
        return set_error(m, CST_E_STATE, "%s is fixed once the run has started",
                         cst_param_name(id));
    if (!isfinite(value)) /* NaN means "not given", which a running model's parameter is not */
        return set_error(m, CST_E_PARAM, "%s must be finite (got %g)", cst_param_name(id), value);
    const double old = m->p[id];
    m->p[id] = value;
    char msg[CST_ERR_SIZE];
    if (cst_validate(m, 0, msg, (int)sizeof msg) > 0) {
        m->p[id] = old;
        return set_error(m, CST_E_PARAM, "%s", first_problem(msg));
    }
    model_derive(m);
    int rc = model_build_breakpoints(m);
    if (rc)
        return rc;
    m->anchor = m->w->t;
    return model_settle_modes(m, m->w->t, m->w->y, 0);
}

/* ---- names and nominals of the states ------------------------------------------- */

const char *cst_state_name(const cst_model *m, int i)
{
    return m->initialized && i >= 0 && i < m->n ? model_state_name(m, i) : NULL;
}

int cst_get_state_nominals(const cst_model *m, double *nominal)
{
    if (!m->initialized)
        return CST_E_STATE;
    for (int i = 0; i < m->n; i++)
        nominal[i] = m->w->scale[i];
    return 0;
}

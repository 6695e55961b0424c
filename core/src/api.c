/*
 * Public API of the cstsim core: model lifetime, setup, running and the
 * results of a run.  See cstsim.h.
 */
#include "internal.h"

#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define IN_RANGE(i, n) ((i) >= 0 && (i) < (n))

/* ---- lifetime ------------------------------------------------------------ */

cst_model *cst_create(void)
{
    cst_model *m = calloc(1, sizeof *m);
    if (!m)
        return NULL;
    for (int i = 0; i < CST_NUM_PARAMS; i++)
        m->p[i] = cst_param_default(i);
    m->rtol = 1e-6;
    m->step_budget = CST_STEP_BUDGET_DEFAULT;
    return m;
}

static void free_htc(htc_table *h)
{
    free(h->force);
    free(h->speed);
    free(h->values);
    memset(h, 0, sizeof *h);
}

void model_free_setup(cst_model *m)
{
    free_htc(&m->htc);
    motor_curve_free(&m->curve);
    for (int s = 0; s < CST_NUM_SIGNALS; s++) {
        free(m->sig[s].t);
        free(m->sig[s].v);
        memset(&m->sig[s], 0, sizeof m->sig[s]);
    }
}

void cst_free(cst_model *m)
{
    if (!m)
        return;
    model_free_setup(m);
    free(m->bp);
    free(m->hist.t);
    free(m->hist.v);
    free(m->hist.hunt);
    free(m->hist_f.t);
    free(m->hist_f.v);
    free(m->hist_f.hunt);
    free(m->scratch);
    free(m->belt_T);
    free(m->dense_y);
    free(m->oil_cache);
    free(m->groove_cache);
    if (!m->host) /* a follower borrows its master's solver */
        ros_destroy(m->w);
    free(m);
}

static double *dup(const double *src, int n)
{
    double *d = malloc((size_t)(n > 0 ? n : 1) * sizeof(double));
    if (d && n > 0)
        memcpy(d, src, (size_t)n * sizeof(double));
    return d;
}

cst_model *cst_clone_setup(const cst_model *src)
{
    cst_model *m = cst_create();
    if (!m)
        return NULL;
    memcpy(m->p, src->p, sizeof m->p);
    m->rtol = src->rtol;
    m->has_carry = src->has_carry;
    memcpy(m->carry, src->carry, sizeof m->carry);
    m->max_step = src->max_step;
    m->fixed_step = src->fixed_step;
    m->step_budget = src->step_budget;
    m->jac_differences = src->jac_differences;
    if (src->htc.nf > 0 &&
        cst_set_htc_table(m, src->htc.nf, src->htc.force, src->htc.nn, src->htc.speed,
                          src->htc.values) != 0) {
        cst_free(m);
        return NULL;
    }
    const motor_curve *c = &src->curve;
    if (c->n > 0 && cst_set_motor_curve(m, c->n, c->s, c->T, c->I) != 0) {
        cst_free(m);
        return NULL;
    }
    for (int s = 0; s < CST_NUM_SIGNALS; s++) {
        const cst_signal *from = &src->sig[s];
        if (from->n == 0)
            continue;
        /* copied as is: an input (cst_set_input) has a time of -inf that
         * cst_set_signal would refuse */
        cst_signal *to = &m->sig[s];
        to->t = dup(from->t, from->n);
        to->v = dup(from->v, from->n);
        if (!to->t || !to->v) {
            cst_free(m);
            return NULL;
        }
        to->n = from->n;
        to->interp = from->interp;
    }
    return m;
}

/* ---- setup ---------------------------------------------------------------- */

int cst_set_param(cst_model *m, int id, double value)
{
    if (!IN_RANGE(id, CST_NUM_PARAMS))
        return set_error(m, CST_E_RANGE, "unknown parameter id %d", id);
    m->p[id] = value;
    m->initialized = 0;
    return 0;
}

double cst_get_param(const cst_model *m, int id)
{
    return IN_RANGE(id, CST_NUM_PARAMS) ? m->p[id] : NAN;
}

static int increasing(const double *x, int n)
{
    for (int i = 0; i < n; i++)
        if (!isfinite(x[i]) || (i > 0 && !(x[i] > x[i - 1])))
            return 0;
    return 1;
}

/* A refused table leaves the previous one in place. */
int cst_set_htc_table(cst_model *m, int n_force, const double *force, int n_speed,
                      const double *speed, const double *values)
{
    if (n_force == 0) {
        free_htc(&m->htc);
        m->initialized = 0;
        return 0;
    }
    if (n_force < 1 || n_speed < 1)
        return set_error(m, CST_E_PARAM, "HTC table needs at least one force and one speed");
    if (!increasing(force, n_force) || !increasing(speed, n_speed))
        return set_error(m, CST_E_PARAM,
                         "HTC table axes must be finite and strictly increasing");
    for (int i = 0; i < n_force * n_speed; i++)
        if (!isfinite(values[i]) || values[i] < 0.0)
            return set_error(m, CST_E_PARAM,
                             "HTC table value %d is %g; values must be finite and >= 0", i,
                             values[i]);
    htc_table t = {n_force, n_speed, dup(force, n_force), dup(speed, n_speed),
                   dup(values, n_force * n_speed)};
    if (!t.force || !t.speed || !t.values) {
        free_htc(&t);
        return set_error(m, CST_E_MEMORY, "out of memory");
    }
    free_htc(&m->htc);
    m->htc = t;
    m->initialized = 0;
    return 0;
}

/* A refused curve leaves the previous one in place. */
int cst_set_motor_curve(cst_model *m, int n, const double *slip, const double *torque,
                        const double *current)
{
    if (n == 0) {
        motor_curve_free(&m->curve);
        m->initialized = 0;
        return 0;
    }
    motor_curve c;
    char why[CST_ERR_SIZE];
    const int rc = motor_curve_set(&c, n, slip, torque, current, why, (int)sizeof why);
    if (rc == 2)
        return set_error(m, CST_E_MEMORY, "out of memory");
    if (rc)
        return set_error(m, CST_E_PARAM, "motor.curve: %s", why);
    motor_curve_free(&m->curve);
    m->curve = c;
    m->initialized = 0;
    return 0;
}

int cst_set_signal(cst_model *m, int signal, int n, const double *t, const double *v,
                   int interpolation)
{
    if (!IN_RANGE(signal, CST_NUM_SIGNALS))
        return set_error(m, CST_E_RANGE, "unknown signal id %d", signal);
    cst_signal *s = &m->sig[signal];
    if (n == 0) {
        free(s->t);
        free(s->v);
        memset(s, 0, sizeof *s);
        m->initialized = 0;
        return 0;
    }
    if (n < 0)
        return set_error(m, CST_E_PARAM, "signal %s: negative length", cst_signal_name(signal));
    if (interpolation != CST_INTERP_LINEAR && interpolation != CST_INTERP_PREVIOUS)
        return set_error(m, CST_E_PARAM, "signal %s: unknown interpolation %d",
                         cst_signal_name(signal), interpolation);
    for (int i = 0; i < n; i++) {
        if (!isfinite(t[i]) || !isfinite(v[i]))
            return set_error(m, CST_E_PARAM, "signal %s: point %d is not finite (t = %g, v = %g)",
                             cst_signal_name(signal), i, t[i], v[i]);
        if (fabs(v[i]) > CST_PLAUSIBLE_MAX)
            return set_error(m, CST_E_PARAM,
                             "signal %s: point %d (v = %g) is beyond physical plausibility "
                             "(magnitudes up to %g in SI units)",
                             cst_signal_name(signal), i, v[i], CST_PLAUSIBLE_MAX);
        if (i > 0 && t[i] < t[i - 1])
            return set_error(m, CST_E_PARAM,
                             "signal %s: time goes backwards at point %d (%g after %g)",
                             cst_signal_name(signal), i, t[i], t[i - 1]);
        if (i > 1 && t[i] == t[i - 1] && t[i - 1] == t[i - 2])
            return set_error(m, CST_E_PARAM, "signal %s: time %g appears more than twice",
                             cst_signal_name(signal), t[i]);
    }
    double *tt = dup(t, n), *vv = dup(v, n);
    if (!tt || !vv) {
        free(tt);
        free(vv);
        return set_error(m, CST_E_MEMORY, "out of memory");
    }
    free(s->t);
    free(s->v);
    s->t = tt;
    s->v = vv;
    s->n = n;
    s->interp = interpolation;
    m->initialized = 0;
    return 0;
}

int cst_set_solver(cst_model *m, double rtol, double max_step, double fixed_step)
{
    if (!(rtol > 0.0 && rtol < 1.0))
        return set_error(m, CST_E_PARAM, "rtol must be in (0, 1), got %g", rtol);
    if (!(max_step >= 0.0) || !(fixed_step >= 0.0))
        return set_error(m, CST_E_PARAM, "max_step and fixed_step must be >= 0");
    m->rtol = rtol;
    m->max_step = max_step;
    m->fixed_step = fixed_step;
    m->initialized = 0;
    return 0;
}

/* one flag for the process: a stop asked for (Ctrl-C) stops every model's run */
static volatile sig_atomic_t stop_requested = 0;

void cst_request_stop(void) { stop_requested = 1; }
void cst_clear_stop(void) { stop_requested = 0; }
int cst_stop_requested(void) { return stop_requested != 0; }

int cst_set_step_budget(cst_model *m, double max_steps)
{
    if (!(max_steps >= 1.0) || !isfinite(max_steps))
        return set_error(m, CST_E_PARAM, "the step budget must be a number of steps >= 1, got %g",
                         max_steps);
    m->step_budget = floor(max_steps);
    if (m->w)
        m->w->max_steps = m->step_budget;
    return 0;
}

int cst_set_jacobian(cst_model *m, int how)
{
    if (how != CST_JACOBIAN_AUTO && how != CST_JACOBIAN_DIFFERENCES)
        return set_error(m, CST_E_PARAM, "the Jacobian is CST_JACOBIAN_AUTO (0) or "
                                         "CST_JACOBIAN_DIFFERENCES (1), got %d", how);
    m->jac_differences = how == CST_JACOBIAN_DIFFERENCES;
    return 0;
}

int cst_jacobian_is_analytic(const cst_model *m)
{
    return m->initialized && !m->jac_differences && model_jacobian_covered(m);
}

int cst_initialize(cst_model *m, double t0)
{
    if (!isfinite(t0))
        return set_error(m, CST_E_PARAM, "start time must be finite");
    if (fabs(t0) > CST_TIME_LIMIT)
        return set_error(m, CST_E_PARAM, "start time %g s is beyond the time limit of +-%g s",
                         t0, CST_TIME_LIMIT);
    return model_initialize(m, t0);
}

/* An end time within the time limit, or an error naming it. */
static int check_end_time(cst_model *m, double t_end)
{
    if (fabs(t_end) > CST_TIME_LIMIT)
        return set_error(m, CST_E_PARAM, "end time %g s is beyond the time limit of +-%g s "
                         "(317 years)", t_end, CST_TIME_LIMIT);
    return 0;
}

/* ---- running ---------------------------------------------------------------- */

/* cst_run's setup: the rows from now to t_end every dt_out into rows, the first
 * of them written. */
static int run_begin(cst_model *m, const char *who, double t_end, double dt_out, double *rows,
                     int max_rows)
{
    if (!m->initialized)
        return set_error(m, CST_E_STATE, "%s called before cst_initialize", who);
    const double t = m->w->t;
    if (!(t_end > t))
        return set_error(m, CST_E_PARAM, "end time %g must be after the current time %g", t_end,
                         t);
    if (check_end_time(m, t_end))
        return CST_E_PARAM;
    if (!(dt_out > 0.0))
        return set_error(m, CST_E_PARAM, "output interval must be > 0, got %g", dt_out);
    const double span = (t_end - t) / dt_out;
    const double need = floor(span + 1e-9) + 2.0;
    if (need > (double)max_rows)
        return set_error(m, CST_E_RANGE, "output buffer holds %d rows, %.0f needed", max_rows,
                         need);
    m->rows = rows;
    m->max_rows = max_rows;
    m->nrows = 0;
    m->out_t0 = t;
    m->out_dt = dt_out;
    m->out_end = t_end;
    ros_first_step(m->w, t_end); /* the first piece's step is the whole run's */
    model_outputs(m, t, m->w->y, rows);
    model_belt_row(m, 0, t, m->w->y);
    m->nrows = 1;
    drives_run_begin(m, t);
    return 0;
}

/* cst_run's end, after the integration to t_end returned rc: the last row at
 * t_end, and the buffers forgotten. */
static int run_end(cst_model *m, int rc, int *n_rows)
{
    const double t_end = m->out_end;
    if (rc == 0 && m->nrows < m->max_rows && output_time(m, m->nrows) >= t_end) {
        model_outputs(m, t_end, m->w->y, m->rows + (size_t)m->nrows * CST_NUM_OUTPUTS);
        model_belt_row(m, m->nrows, t_end, m->w->y);
        m->nrows++;
    }
    *n_rows = m->nrows;
    m->rows = NULL;
    m->belt_rows = NULL;
    drives_run_end(m, rc);
    return rc;
}

int cst_run(cst_model *m, double t_end, double dt_out, double *rows, int max_rows, int *n_rows)
{
    int rc = run_begin(m, "cst_run", t_end, dt_out, rows, max_rows);
    if (rc)
        return rc;
    return run_end(m, model_advance(m, t_end), n_rows);
}

int cst_run_begin(cst_model *m, double t_end, double dt_out, double *rows, int max_rows)
{
    if (m->n_drives > 0)
        return set_error(m, CST_E_STATE, "several drives run in one cst_run, not in pieces");
    return run_begin(m, "cst_run_begin", t_end, dt_out, rows, max_rows);
}

/* The first static breakpoint (an input table's time, ...) at or after t and
 * after the current time, INFINITY if none. */
static double breakpoint_from(const cst_model *m, double t)
{
    const double after = dmax(t, m->w->t);
    int lo = 0, hi = m->nbp;
    while (lo < hi) {
        const int mid = (lo + hi) / 2;
        if (m->bp[mid] >= after)
            hi = mid;
        else
            lo = mid + 1;
    }
    while (lo < m->nbp && !(m->bp[lo] > m->w->t))
        lo++;
    return lo < m->nbp ? m->bp[lo] : INFINITY;
}

int cst_run_piece(cst_model *m, double t_until, int *n_rows, int *done)
{
    *done = 0;
    *n_rows = 0;
    if (!m->rows)
        return set_error(m, CST_E_STATE, "cst_run_piece without a run begun by cst_run_begin");
    const double t_end = m->out_end;
    const double t_bp = t_until < t_end ? breakpoint_from(m, t_until) : INFINITY;
    if (!(t_bp < t_end)) {
        *done = 1;
        return run_end(m, model_advance(m, t_end), n_rows);
    }
    int rc = model_advance(m, t_bp);
    if (rc == 0) {
        /* one cst_run stops at t_bp too unless its last step began so close before it that
         * the breakpoint's rounding skips it (model_next_breakpoint): then this piece took
         * a step that run does not take */
        const double t0 = m->w->t_step0;
        if (t_bp > t0 + 1e-12 * (1.0 + fabs(t0))) {
            *n_rows = m->nrows;
            return 0;
        }
        rc = set_error(m, CST_E_PIECE,
                       "a piece of the run ended at the breakpoint t = %.17g s within rounding "
                       "of the step before it (from t = %.17g s), where one cst_run does not "
                       "stop: run it in one piece",
                       t_bp, t0);
    }
    *done = 1;
    *n_rows = m->nrows;
    m->rows = NULL;
    m->belt_rows = NULL;
    return rc;
}

void cst_run_end(cst_model *m)
{
    m->rows = NULL;
    m->belt_rows = NULL;
}

int cst_advance(cst_model *m, double t_target)
{
    if (!m->initialized)
        return set_error(m, CST_E_STATE, "cst_advance called before cst_initialize");
    if (!(t_target >= m->w->t))
        return set_error(m, CST_E_PARAM, "cannot advance backwards from %g to %g", m->w->t,
                         t_target);
    if (check_end_time(m, t_target))
        return CST_E_PARAM;
    return model_advance(m, t_target);
}

int cst_get_outputs(const cst_model *m, double *out)
{
    if (!m->initialized)
        return CST_E_STATE;
    model_outputs((cst_model *)m, m->w->t, m->w->y, out);
    return 0;
}

double cst_get_time(const cst_model *m)
{
    return m->initialized ? m->w->t : NAN;
}

int cst_get_stats(const cst_model *m, cst_stats *stats)
{
    if (!m->w)
        return CST_E_STATE;
    *stats = m->w->stats;
    return 0;
}

int cst_get_summary(const cst_model *m, cst_summary *s)
{
    if (!m->initialized)
        return CST_E_STATE;
    double out[CST_NUM_OUTPUTS];
    model_outputs((cst_model *)m, m->w->t, m->w->y, out);
    s->peak_disc_temperature = m->peak_T;
    s->time_of_peak = m->peak_t;
    s->lockup_time = m->lockup_t;
    s->breakaway_time = m->breakaway_t;
    s->clutch_heat = out[CST_OUT_CLUTCH_HEAT];
    s->cooling_heat = out[CST_OUT_COOLING_HEAT];
    s->stored_heat = model_heat_stored(m, m->w->y);
    s->input_work = out[CST_OUT_INPUT_WORK];
    s->load_work = out[CST_OUT_LOAD_WORK];
    s->kinetic_energy_start = m->ke0;
    s->kinetic_energy_end = out[CST_OUT_KINETIC_ENERGY];
    s->t_start = m->t0;
    s->t_end = m->w->t;
    s->slip_duration = m->slip_dur;
    s->htc_edge_duration = m->edge_dur;
    s->peak_at_htc_edge = m->peak_at_edge ? 1.0 : 0.0;
    s->peak_outlet_temperature =
        m->stream ? dmax(m->peak_out, out[CST_OUT_OIL_OUTLET_TEMPERATURE]) : NAN;
    s->peak_sump_temperature = m->sump ? dmax(m->peak_sump, out[CST_OUT_SUMP_TEMPERATURE]) : NAN;
    s->cooler_heat = out[CST_OUT_COOLER_HEAT];
    s->case_heat = out[CST_OUT_CASE_HEAT];
    s->reservoir_heat = out[CST_OUT_RESERVOIR_HEAT];
    s->oxidation_index = out[CST_OUT_OXIDATION_INDEX];
    s->time_above_limit = out[CST_OUT_TIME_ABOVE_LIMIT];
    s->degree_seconds_above_limit = out[CST_OUT_DEGREE_SECONDS_ABOVE_LIMIT];
    s->mesh_heat = out[CST_OUT_MESH_HEAT];
    s->peak_motor_current = m->motor == CST_MOTOR_INDUCTION && induction_has_current(&m->im)
                                ? dmax(m->peak_current, out[CST_OUT_MOTOR_CURRENT])
                                : NAN;
    return 0;
}

int cst_reset_peaks(cst_model *m)
{
    if (!m->initialized)
        return set_error(m, CST_E_STATE, "cst_reset_peaks called before cst_initialize");
    double out[CST_NUM_OUTPUTS];
    model_outputs(m, m->w->t, m->w->y, out);
    m->peak_T = out[CST_OUT_DISC_TEMPERATURE];
    m->peak_t = m->w->t;
    m->peak_at_edge = m->m_ring != RING_LOCKED && model_table_at_edge(m);
    m->peak_out = out[CST_OUT_OIL_OUTLET_TEMPERATURE];
    m->peak_sump = out[CST_OUT_SUMP_TEMPERATURE];
    m->peak_current = out[CST_OUT_MOTOR_CURRENT];
    return 0;
}

double cst_ring_speed_reference(double w_free, double ramp_start, double ramp_time,
                                double pretension_speed, double pretension_time, int shape,
                                double t)
{
    const ring_ramp r = {ramp_start, ramp_time, pretension_speed, pretension_time, shape};
    return ring_reference_ramp(&r, w_free, t, t); /* the piece that holds t itself */
}

double cst_effusivity_split(double k_steel, double rho_steel, double c_steel, double k_lining,
                            double rho_lining, double c_lining)
{
    return thermal_effusivity_split(k_steel, rho_steel, c_steel, k_lining, rho_lining, c_lining);
}

int cst_set_carry(cst_model *m, const double *x)
{
    m->has_carry = x != NULL;
    for (int k = 0; k < CST_CARRY_COUNT; k++)
        m->carry[k] = x ? x[k] : NAN;
    return 0;
}

int cst_get_carry(const cst_model *m, double *x)
{
    if (!m->initialized)
        return CST_E_STATE;
    const int ix[CST_CARRY_COUNT] = {m->ix_T, m->ix_h, m->ix_Td, m->ix_Tpo, m->ix_Ts};
    for (int k = 0; k < CST_CARRY_COUNT; k++)
        x[k] = ix[k] >= 0 ? m->w->y[ix[k]] : NAN;
    return 0;
}

int cst_groove_flow_htc(const cst_model *m, double mdot_face, double w_slip, double F_app,
                        double T_sd, double T_in, double out[5])
{
    if (!m->initialized || !isfinite(m->grv.count))
        return CST_E_STATE;
    const double mdot_ch = isnan(mdot_face)
                               ? oil_density(&m->oil, T_in) * m->lube_flow / m->dnode.faces
                               : mdot_face;
    double re;
    out[0] = groove_htc(&m->grv, &m->oil, mdot_ch, T_in, T_sd, &re);
    out[1] = groove_slip_htc(&m->grv, &m->oil, w_slip, 0.5 * (T_sd + T_in));
    out[2] = groove_combine(&m->grv, out[0], out[1], F_app);
    out[3] = re;
    const double c_ch = mdot_ch * oil_heat_capacity(&m->oil, 0.5 * (T_in + T_sd));
    double eps;
    stream_face_heat(out[2], m->disc.area, c_ch, T_sd, T_in, &eps);
    out[4] = c_ch * eps / m->disc.area;
    return 0;
}

double cst_htc_edge_time(const cst_model *m)
{
    return m->initialized ? m->edge_t : NAN;
}

int cst_event_count(const cst_model *m) { return m->nev; }

int cst_event_get(const cst_model *m, int i, double *time, int *kind)
{
    if (!IN_RANGE(i, m->nev))
        return CST_E_RANGE;
    *time = m->ev_t[i];
    *kind = m->ev_k[i];
    return 0;
}

const char *cst_last_error(const cst_model *m)
{
    return m->err;
}

int cst_features(const cst_model *m)
{
    return model_features(m);
}

/*
 * Discrete modes and time breakpoints of the model.
 *
 * An event function of model.c that reaches zero inside a step is located by
 * the solver, which then calls model_on_event: the mode is switched here
 * (with what the new mode implies: a lockup or a sticking belt stands exactly
 * still), logged, and the HTC delay's history gets a sample of its own (a
 * kink or jump of the table value), together with a breakpoint one delay
 * later, where the delayed value has the same kink.  Time breakpoints (input
 * tables, the valve sequence, the ramp, each also one delay later) stop the
 * solver exactly; model_settle_modes then brings every mode in line with the
 * state, as it does at the start.
 */
#include "internal.h"

#include <stdlib.h>
#include <string.h>

static void log_event(cst_model *m, double t, int kind)
{
    if (m->nev < CST_EVENT_LOG_CAP) {
        m->ev_t[m->nev] = t;
        m->ev_k[m->nev] = kind;
        m->nev++;
    }
    if (kind == CST_EV_LOCKUP && isnan(m->lockup_t))
        m->lockup_t = t;
    if (kind == CST_EV_CARRIER_START && isnan(m->breakaway_t))
        m->breakaway_t = t;
}

/* The HTC table is read at (or beyond) its grid's last force or speed, where it
 * holds its edge values. */
int model_table_at_edge(const cst_model *m)
{
    return m->use_table &&
           (htc_cell_at_edge(m->htc.nf, m->m_cell_f) || htc_cell_at_edge(m->htc.nn, m->m_cell_n));
}

/* The time from the last call to t passed in the current modes (which change
 * only at the ends of accepted pieces): add it to the time the ring slipped,
 * and to the time it slipped with the table at its edge.  A t not after the
 * last one adds nothing. */
void model_note_time(cst_model *m, double t)
{
    if (!(t > m->acct_t))
        return;
    if (m->m_ring != RING_LOCKED) {
        m->slip_dur += t - m->acct_t;
        if (model_table_at_edge(m))
            m->edge_dur += t - m->acct_t;
    }
    m->acct_t = t;
}

/* The summary's peak temperature, at the end of an accepted piece, and
 * whether it was reached while the ring slipped with the table at its edge. */
void model_note_peak(cst_model *m, double t, double T)
{
    if (T > m->peak_T) {
        m->peak_T = T;
        m->peak_t = t;
        m->peak_at_edge = m->m_ring != RING_LOCKED && model_table_at_edge(m);
    }
}

/* ---- the HTC delay's history -------------------------------------------------- */

void model_add_delayed_breakpoint(cst_model *m, double t)
{
    if (!m->has_delay || m->ndbp >= CST_DELAYED_BP_CAP)
        return;
    const double tb = t + m->delay;
    int i = m->ndbp;
    while (i > 0 && m->dbp[i - 1] > tb) {
        m->dbp[i] = m->dbp[i - 1];
        i--;
    }
    m->dbp[i] = tb;
    m->ndbp++;
}

/* Sample the table HTC at (t, y) into the delay's history: forced at a switch or
 * a jump (a sample of its own there), otherwise only if spaced from the last
 * sample, which is decided before the model is evaluated. */
int model_record_htc(cst_model *m, double t, const double *y, int force)
{
    if (!m->has_delay || !history_wants(&m->hist, t, force))
        return 0;
    alg a;
    const int rc = model_eval(m, t, y, &a);
    if (rc)
        return rc;
    if (history_append(&m->hist, t, a.h_now, t - m->delay - m->hist.min_spacing, force))
        return set_error(m, CST_E_SOLVER, "HTC history buffer full at t = %.9g s", t);
    return 0;
}

/* ---- switching one mode ---------------------------------------------------------- */

/* The ring: with a prescribed slip its sign; else a held ring breaks away in
 * the direction the reaction pushes it, and a ring that reaches standstill is
 * held if the clutch can hold it (Eq. 5.1), else it turns on the other way. */
static int switch_ring(cst_model *m, double t, const double *y)
{
    alg a;
    int rc;
    if (m->kin != CST_KIN_GEARBOX) {
        m->m_ring = m->m_ring == RING_SLIP_POS ? RING_SLIP_NEG : RING_SLIP_POS;
    } else if (m->m_ring == RING_LOCKED) {
        if ((rc = model_eval(m, t, y, &a)))
            return rc;
        m->m_ring = a.tau[2] >= 0.0 ? RING_SLIP_POS : RING_SLIP_NEG;
        log_event(m, t, CST_EV_BREAKAWAY);
    } else {
        m->m_ring = RING_LOCKED;
        if ((rc = model_eval(m, t, y, &a)))
            return rc;
        if (m->lockup == CST_LOCKUP_SWITCH || fabs(a.tau[2]) <= a.cap)
            log_event(m, t, CST_EV_LOCKUP);
        else /* the clutch cannot hold: the ring turns the other way */
            m->m_ring = a.tau[2] >= 0.0 ? RING_SLIP_POS : RING_SLIP_NEG;
    }
    return 0;
}

/* The conveyor: a stuck belt breaks away, a moving one that stops sticks if
 * static friction holds it (load.c decides both from the holding torque). */
static int switch_carrier(cst_model *m, double t, const double *y)
{
    alg a;
    int rc;
    if (m->m_car == CAR_STUCK) {
        if ((rc = model_eval(m, t, y, &a)))
            return rc;
        m->m_car = load_conveyor_start(&m->conv, a.tau[1]);
    } else {
        m->m_car = CAR_STUCK;
        if ((rc = model_eval(m, t, y, &a)))
            return rc;
        m->m_car = load_conveyor_stop(&m->conv, a.tau[1]);
        if (m->m_car == CAR_STUCK) {
            log_event(m, t, CST_EV_CARRIER_STOP);
            return 0;
        }
    }
    log_event(m, t, m->m_car == CAR_FORWARD ? CST_EV_CARRIER_START : CST_EV_CARRIER_BACK);
    return 0;
}

/* A PI's output reaches a limit or leaves it. */
static int switch_pi(cst_model *m, int k, double t, const double *y)
{
    alg a;
    const int rc = model_eval(m, t, y, &a);
    if (rc)
        return rc;
    int *mode = k == EV_RING_PI ? &m->m_rpi : &m->m_mpi;
    const pi_gains *g = k == EV_RING_PI ? &m->ring_pi : &m->motor_pi;
    *mode = pi_switch(k == EV_RING_PI ? a.u_ring : a.u_mot, g->lo, g->hi, *mode);
    log_event(m, t, *mode == PI_FREE ? CST_EV_DESATURATION : CST_EV_SATURATION);
    return 0;
}

/* The lookup point crosses into another grid cell of the HTC table. */
static int switch_cell(cst_model *m, int k, double t, const double *y)
{
    alg a;
    const int rc = model_eval(m, t, y, &a);
    if (rc)
        return rc;
    if (k == EV_CELL_F)
        m->m_cell_f = htc_cell(m->htc.force, m->htc.nf, a.F_lk);
    else
        m->m_cell_n = htc_cell(m->htc.speed, m->htc.nn, a.n_lk);
    return 0;
}

/* The cells and the ring's mode change only in model_switch_mode: note when
 * the table is first read at (or beyond) its grid's last force or speed while
 * the ring slips, where the HTC is held at the edge values. */
static void note_table_edge(cst_model *m, double t)
{
    if (isnan(m->edge_t) && m->m_ring != RING_LOCKED && model_table_at_edge(m))
        m->edge_t = t;
}

/* Switch mode k after its event function crossed zero at (t, y). */
int model_switch_mode(cst_model *m, int k, double t, const double *y)
{
    int rc = 0;
    switch (k) {
    case EV_RING:
        rc = switch_ring(m, t, y);
        break;
    case EV_CARRIER:
        rc = switch_carrier(m, t, y);
        break;
    case EV_RING_PI:
    case EV_MOTOR_PI:
        rc = switch_pi(m, k, t, y);
        break;
    case EV_ENGAGE:
        m->m_eng = !m->m_eng;
        log_event(m, t, m->m_eng ? CST_EV_ENGAGE : CST_EV_DISENGAGE);
        break;
    case EV_LAG:
        m->m_lag = m->m_lag == LAG_RISE ? LAG_FALL : LAG_RISE;
        log_event(m, t, m->m_lag == LAG_RISE ? CST_EV_HTC_RISE : CST_EV_HTC_FALL);
        break;
    case EV_TREND:
        m->m_trend = m->m_trend == TREND_UP ? TREND_DOWN : TREND_UP;
        break;
    case EV_CELL_F:
    case EV_CELL_N:
        rc = switch_cell(m, k, t, y);
        break;
    default:
        break;
    }
    if (rc)
        return rc;
    note_table_edge(m, t);
    return 0;
}

/* ---- located events and settling -------------------------------------------------- */

int model_on_event(void *ctx, int k, double t, double *y)
{
    cst_model *m = ctx;
    const int was_locked = m->m_ring == RING_LOCKED;
    int rc = model_switch_mode(m, k, t, y);
    if (rc)
        return rc;
    if (k == EV_RING && m->kin == CST_KIN_GEARBOX && m->lockup == CST_LOCKUP_STICK_SLIP &&
        !was_locked && m->m_ring == RING_LOCKED) {
        /* the located root leaves |omega_R| ~ 1e-13: make the held ring stand
         * exactly still, the carrier taking up the difference (Eq. 3.1) */
        y[m->ix_wR] = 0.0;
        y[m->ix_wC] = gearbox_carrier_speed_ring_held(m->alpha, y[m->ix_wS]);
    }
    if (k == EV_CARRIER && m->m_car == CAR_STUCK && m->m_ring != RING_LOCKED) {
        /* likewise a belt that sticks stands exactly still */
        y[m->ix_wC] = 0.0;
        y[m->ix_wR] = gearbox_ring_speed_carrier_held(m->alpha, y[m->ix_wS]);
    }
    if (k != EV_TREND && k != EV_LAG)
        model_add_delayed_breakpoint(m, t);
    return model_record_htc(m, t, y, 1);
}

/* Bring every mode in line with the state at (t, y): at the start, after time
 * breakpoints and input changes (where inputs may have jumped), and with
 * `located` for events an integrator has located (Model Exchange's event mode),
 * which get the snaps of the state and the history samples of model_on_event. */
int model_settle_modes(cst_model *m, double t, double *y, int located)
{
    model_note_time(m, t); /* the time until now passed in the modes as they were */
    for (int pass = 0; pass < 4; pass++) {
        alg a;
        double g[N_EV];
        int rc = model_eval(m, t, y, &a);
        if (rc)
            return rc;
        model_events_from(m, &a, g);
        int changed = 0;
        for (int k = 0; k < N_EV; k++) {
            if (g[k] < 0.0) {
                if ((rc = located ? model_on_event(m, k, t, y) : model_switch_mode(m, k, t, y)))
                    return rc;
                changed = 1;
            }
        }
        if (!changed)
            return 0;
    }
    return 0;
}

/* ---- time breakpoints ------------------------------------------------------------- */

double model_next_breakpoint(void *ctx, double t)
{
    cst_model *m = ctx;
    const double tol = 1e-12 * (1.0 + fabs(t));
    double tb = INFINITY;
    /* static: binary search for the first > t + tol */
    int lo = 0, hi = m->nbp;
    while (lo < hi) {
        const int mid = (lo + hi) / 2;
        if (m->bp[mid] > t + tol)
            hi = mid;
        else
            lo = mid + 1;
    }
    if (lo < m->nbp)
        tb = m->bp[lo];
    /* delayed: drop the passed ones */
    int drop = 0;
    while (drop < m->ndbp && m->dbp[drop] <= t + tol)
        drop++;
    if (drop > 0) {
        memmove(m->dbp, m->dbp + drop, (size_t)(m->ndbp - drop) * sizeof(double));
        m->ndbp -= drop;
    }
    if (m->ndbp > 0 && m->dbp[0] < tb)
        tb = m->dbp[0];
    return tb;
}

int model_on_breakpoint(void *ctx, double t, double *y)
{
    cst_model *m = ctx;
    const int rc = model_settle_modes(m, t, y, 0);
    return rc ? rc : model_record_htc(m, t, y, 1);
}

static int add_bp(double *bp, int n, double t)
{
    if (isfinite(t))
        bp[n++] = t;
    return n;
}

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* The static breakpoints: every input table time, the valve sequence's times
 * and the ramp's ends, and each of them again one HTC delay later; sorted,
 * without repeats. */
int model_build_breakpoints(cst_model *m)
{
    int total = 10;
    for (int s = 0; s < CST_NUM_SIGNALS; s++)
        total += m->sig[s].n;
    total *= 2; /* and each delayed by the HTC delay */
    free(m->bp);
    m->bp = malloc((size_t)total * sizeof(double));
    if (!m->bp)
        return set_error(m, CST_E_MEMORY, "out of memory");
    int n = 0;
    for (int s = 0; s < CST_NUM_SIGNALS; s++)
        for (int i = 0; i < m->sig[s].n; i++)
            n = add_bp(m->bp, n, m->sig[s].t[i]);
    if (m->ctrl == CST_CTRL_PRESSURE_PI) {
        n = add_bp(m->bp, n, P(m, FILL_TIME));
        n = add_bp(m->bp, n, P(m, RELEASE_TIME));
    }
    if (!model_has_signal(m, CST_SIG_RING_SPEED_REFERENCE)) { /* the ramp, a controller's or an output's */
        n = add_bp(m->bp, n, P(m, RAMP_START));
        n = add_bp(m->bp, n, P(m, RAMP_START) + P(m, PRETENSION_TIME) + P(m, RAMP_TIME));
        if (P(m, PRETENSION_TIME) > 0.0)
            n = add_bp(m->bp, n, P(m, RAMP_START) + P(m, PRETENSION_TIME));
    }
    if (m->has_delay) {
        const int n0 = n;
        for (int i = 0; i < n0; i++)
            m->bp[n++] = m->bp[i] + m->delay;
    }
    qsort(m->bp, (size_t)n, sizeof(double), cmp_double);
    int u = 0;
    for (int i = 0; i < n; i++)
        if (u == 0 || m->bp[i] > m->bp[u - 1])
            m->bp[u++] = m->bp[i];
    m->nbp = u;
    return 0;
}

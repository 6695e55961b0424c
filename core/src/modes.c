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

/* The peaks of the oil outlet and the sump since the start (or the last
 * cst_mark), at the end of an accepted piece. */
void model_note_oil_peaks(cst_model *m, double T_out, double T_sump)
{
    m->peak_out = dmax(m->peak_out, T_out);
    m->peak_sump = dmax(m->peak_sump, T_sump);
}

/* The induction motor's line current at state y, into its peak: from the motor's
 * speed alone (its curve), without evaluating the model. */
void model_note_current(cst_model *m, const double *y)
{
    if (m->motor != CST_MOTOR_INDUCTION || m->kin != CST_KIN_GEARBOX ||
        !induction_on(&m->im, m->anchor))
        return;
    const double wm = gearbox_input_speed(m->n12, y[m->ix_wS]);
    m->peak_current = dmax(m->peak_current, induction_current(&m->im, wm));
}

/* ---- damage indices (C51, C52) from the dense output ----------------------------- */

/* (C51)'s mass-weighted rate over the oil nodes (the sump and the pack oil, or
 * the single oil at T_in without them) [h/s], and (C52)'s excess [K], at y. */
static void damage_rates(const cst_model *m, double t, const double *y, double *ox, double *exc)
{
    const double T_ox = P(m, OXIDATION_REFERENCE_TEMPERATURE);
    const double dbl = P(m, OXIDATION_DOUBLING_INTERVAL);
    double mass = 0.0, sum = 0.0;
    if (m->sump) {
        mass += m->sump_mass;
        sum += m->sump_mass * thermal_oxidation_rate(y[m->ix_Ts], T_ox, dbl);
    }
    if (m->pack_oil) {
        mass += m->pack_oil_mass;
        sum += m->pack_oil_mass * thermal_oxidation_rate(y[m->ix_Tpo], T_ox, dbl);
    }
    if (mass > 0.0) {
        *ox = sum / mass;
    } else {
        const double T_in = model_has_signal(m, CST_SIG_AMBIENT_TEMPERATURE)
                                ? model_signal(m, CST_SIG_AMBIENT_TEMPERATURE, t)
                                : P(m, AMBIENT_TEMPERATURE);
        *ox = thermal_oxidation_rate(T_in, T_ox, dbl);
    }
    *exc = thermal_excess(y[m->ix_T], P(m, SEPARATOR_LIMIT));
}

/* T_SD - T_lim on the dense output (of T_SD alone: the integrals sample it
 * often, and need no other state) */
static double above(const cst_model *m, const ros_work *w, double t)
{
    return ros_dense_one(w, t, m->ix_T) - P(m, SEPARATOR_LIMIT);
}

/* The states damage_rates reads, T_SD and the oil nodes', on the dense output
 * into y (the others are left as they are). */
static void dense_temperatures(const cst_model *m, const ros_work *w, double t, double *y)
{
    y[m->ix_T] = ros_dense_one(w, t, m->ix_T);
    if (m->sump)
        y[m->ix_Ts] = ros_dense_one(w, t, m->ix_Ts);
    if (m->pack_oil)
        y[m->ix_Tpo] = ros_dense_one(w, t, m->ix_Tpo);
}

/* Three-point Gauss-Legendre on [a, b] of both rates, added to out[0..1]. */
static void gauss3(const cst_model *m, const ros_work *w, double a, double b, double *y,
                   double *out)
{
    static const double x[3] = {-0.7745966692414834, 0.0, 0.7745966692414834};
    static const double wt[3] = {5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0};
    const double c = 0.5 * (a + b), r = 0.5 * (b - a);
    for (int i = 0; i < 3; i++) {
        const double t = c + r * x[i];
        double ox, exc;
        dense_temperatures(m, w, t, y);
        damage_rates(m, t, y, &ox, &exc);
        out[0] += r * wt[i] * ox;
        out[1] += r * wt[i] * exc;
    }
}

/* The damage integrals over [a, b] inside the accepted piece: split where
 * T_SD crosses T_lim (a kink of the excess; found on eight samples and by
 * bisection to 1e-12 of the piece), Gauss on each part, and the time above;
 * a piece 1 K or more below the limit at its ends and middle is one part.
 * out = {oxidation [h], K s above, s above}. */
static void damage_over(const cst_model *m, const ros_work *w, double a, double b, double *out)
{
    double *y = m->dense_y; /* a buffer of its own: the caller's scratch may be in use */
    double ta = a, ga = above(m, w, a);
    /* well below the limit at both ends and the middle (the usual case): no kink to
     * find, nothing above it */
    if (ga < -1.0 && above(m, w, b) < -1.0 && above(m, w, 0.5 * (a + b)) < -1.0) {
        double part[2] = {0.0, 0.0};
        gauss3(m, w, a, b, y, part);
        out[0] += part[0];
        return;
    }
    double edges[10];
    int ne = 0;
    edges[ne++] = a;
    const int ns = 8;
    for (int i = 1; i <= ns && b > a; i++) {
        const double tb = i == ns ? b : a + (b - a) * i / ns;
        const double gb = above(m, w, tb);
        if ((ga > 0.0) != (gb > 0.0)) {
            double lo = ta, hi = tb, glo = ga;
            for (int k = 0; k < 60 && hi - lo > 1e-12 * (b - a); k++) {
                const double mid = 0.5 * (lo + hi), gm = above(m, w, mid);
                if ((gm > 0.0) == (glo > 0.0)) {
                    lo = mid;
                    glo = gm;
                } else {
                    hi = mid;
                }
            }
            edges[ne++] = 0.5 * (lo + hi);
        }
        ta = tb;
        ga = gb;
    }
    edges[ne++] = b;
    for (int k = 0; k + 1 < ne; k++) {
        if (!(edges[k + 1] > edges[k]))
            continue;
        double part[2] = {0.0, 0.0};
        gauss3(m, w, edges[k], edges[k + 1], y, part);
        out[0] += part[0];
        out[1] += part[1];
        if (above(m, w, 0.5 * (edges[k] + edges[k + 1])) > 0.0)
            out[2] += edges[k + 1] - edges[k];
    }
}

/* The damage indices over the accepted piece [t0, t1]: up to t_row for an
 * output row inside it (kept aside for model_outputs), or, with t_row NaN,
 * the whole piece added to the run's totals. */
void model_note_damage(cst_model *m, const ros_work *w, double t0, double t1, double t_row)
{
    double d[3] = {0.0, 0.0, 0.0};
    if (isnan(t_row)) {
        damage_over(m, w, t0, t1, d);
        m->ox_index += d[0];
        m->above_ks += d[1];
        m->above_time += d[2];
        m->dmg_t = t1;
        m->dmg_row = 0;
        return;
    }
    damage_over(m, w, t0, t_row, d);
    m->row_ox = m->ox_index + d[0];
    m->row_above_ks = m->above_ks + d[1];
    m->row_above_time = m->above_time + d[2];
    m->dmg_row = 1;
}

/* The damage integrals' start at (t, y): nothing integrated, the rates there. */
void model_start_damage(cst_model *m, double t, const double *y)
{
    double exc;
    m->dmg_t = t;
    m->ox_index = m->above_time = m->above_ks = 0.0;
    m->dmg_row = 0;
    damage_rates(m, t, y, &m->dmg_ox_rate, &exc);
    m->dmg_gap = y[m->ix_T] - P(m, SEPARATOR_LIMIT);
}

/* Model exchange (no dense output): the damage integrals from dmg_t to t on the
 * importer's completed steps, the oxidation by the trapezoid rule, the lining
 * index with T_SD - T_lim linear over the step (its crossing interpolated). */
void model_note_damage_at(cst_model *m, double t, const double *y)
{
    const double dt = t - m->dmg_t;
    if (!(dt > 0.0))
        return;
    double ox, exc;
    damage_rates(m, t, y, &ox, &exc);
    m->ox_index += 0.5 * dt * (ox + m->dmg_ox_rate);
    const double g0 = m->dmg_gap, g1 = y[m->ix_T] - P(m, SEPARATOR_LIMIT);
    if (g0 > 0.0 && g1 > 0.0) {
        m->above_time += dt;
        m->above_ks += 0.5 * dt * (g0 + g1);
    } else if (g0 > 0.0 || g1 > 0.0) {
        const double f = g0 / (g0 - g1); /* the crossing's share of the step */
        const double up = g0 > 0.0 ? f * dt : (1.0 - f) * dt;
        m->above_time += up;
        m->above_ks += 0.5 * up * (g0 > 0.0 ? g0 : g1);
    }
    m->dmg_t = t;
    m->dmg_ox_rate = ox;
    m->dmg_gap = g1;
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
    /* the history needs the drivers alone, not the heat transfer */
    const int rc = model_htc_drivers(m, t, y, &a);
    if (rc)
        return rc;
    const double oldest = t - m->delay - m->hist.min_spacing;
    /* groove flow delays its drivers, |omega_slip| and F_app (C8); the table its value */
    if (history_append(&m->hist, t, m->groove ? a.n_lk : a.h_now, oldest, force) ||
        (m->groove && history_append(&m->hist_f, t, a.F_lk, oldest, force)))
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

/* The switch model's lockup (Eq. 5.1) at |omega_R| = omega_R,tol: the clutch
 * stops the ring at once (docs/model.md section 5).  The impulse that does it
 * is the gearbox's reaction to the ring's speed change -omega_R with the sun
 * held by a speed source and the carrier by a stuck belt (gearbox_solve with
 * velocity changes for accelerations, without the meshes' losses); the
 * clutch dissipates P omega_R / 2 of it (the ring's speed falling linearly
 * through the impact), which goes into the clutch heat and the separators,
 * and a speed source does the work that changes the kinetic energy beside it
 * (without one, the heat is the kinetic energy lost). */
static void switch_lock_stop(cst_model *m, double *y)
{
    const double wR = y[m->ix_wR];
    int fixed[3] = {m->motor == CST_MOTOR_SPEED_SOURCE, m->m_car == CAR_STUCK, 1};
    double tau[3] = {0.0, 0.0, 0.0}, dw[3] = {0.0, 0.0, -wR}, F;
    if (gearbox_solve(&m->gear, fixed, tau, dw, 0.0, &F) != 0)
        return;
    const double ke0 = gearbox_kinetic_energy(&m->gear, y[m->ix_wS], y[m->ix_wC], wR);
    y[m->ix_wS] += fixed[0] ? 0.0 : dw[0];
    y[m->ix_wC] += fixed[1] ? 0.0 : dw[1];
    y[m->ix_wR] = 0.0;
    const double ke1 = gearbox_kinetic_energy(&m->gear, y[m->ix_wS], y[m->ix_wC], 0.0);
    const double heat = dmax(tau[2] * wR / 2.0, 0.0);
    y[m->ix_Q] += heat;
    y[m->ix_Win] += ke1 - ke0 + heat;
    /* the heat of the impact (kJ against the start's MJ) into the separators */
    y[m->ix_T] += heat / (m->disc.discs * m->disc.heat_capacity);
}

int model_on_event(void *ctx, int k, double t, double *y)
{
    cst_model *m = ctx;
    const int was_locked = m->m_ring == RING_LOCKED;
    int rc = model_switch_mode(m, k, t, y);
    if (rc)
        return rc;
    if (k == EV_RING && m->kin == CST_KIN_GEARBOX && m->lockup == CST_LOCKUP_SWITCH &&
        !was_locked && m->m_ring == RING_LOCKED) {
        switch_lock_stop(m, y);
    } else if (k == EV_RING && m->kin == CST_KIN_GEARBOX && m->lockup == CST_LOCKUP_STICK_SLIP &&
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
    model_note_current(m, y); /* a DOL start's inrush is at its breakpoint */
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
    if (m->motor == CST_MOTOR_INDUCTION)
        n = add_bp(m->bp, n, m->im.start); /* NaN (running from t0): none */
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
    /* give back the room of the repeats: the inputs of a replayed log share their
     * times, and most delayed times are times of the log too (a third of the whole) */
    double *fit = realloc(m->bp, (size_t)(u > 0 ? u : 1) * sizeof(double));
    if (fit)
        m->bp = fit;
    return 0;
}

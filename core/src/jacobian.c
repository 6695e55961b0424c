/*
 * The small model's Jacobian, analytically (docs/numerics.md).
 *
 * model_eval's stages are carried through once more, each quantity with its
 * gradient by the states beside its value (forward mode), in the current
 * discrete modes: the speeds, the friction coefficient mu(T_SD), the
 * controllers' raw outputs, the valve's command and the pressure, the applied
 * force, the motor's, load's and clutch's torques, the planetary stage (linear
 * in the free bodies' torques, so its map is found from three unit solves),
 * the clutch power, the face heat and the rates.  A mode's limit (a PI at its
 * bound, the valve at 0 or the supply, mu at 0) has a zero derivative, as the
 * rates have within the mode.  Two component curves are differenced as
 * scalars, each at a cost of two calls: the induction motor's torque by its
 * speed and the HTC table by its force and slip in its grid cell.
 *
 * It covers one drive on a rigid load with the thesis's heat transfer (the
 * lumped pack, the table or a constant, with or without the delay and the
 * lag); the cooling options, an elastic belt, several drives and the mesh
 * loss keep the solver's finite differences (model_jacobian_covered).
 * tests/test_jacobian.py compares it with central differences of the rates.
 */
#include "internal.h"

#include <string.h>

typedef struct {
    double v[JAC_MAX_DYN];
} grad;

/* g = c x (x may be NULL: g = 0) */
static void g_set(grad *g, int n, double c, const grad *x)
{
    for (int i = 0; i < n; i++)
        g->v[i] = x ? c * x->v[i] : 0.0;
}

/* g += c x */
static void g_add(grad *g, int n, double c, const grad *x)
{
    if (c == 0.0)
        return;
    for (int i = 0; i < n; i++)
        g->v[i] += c * x->v[i];
}

/* the gradient of state j (none for j < 0) */
static void g_state(grad *g, int n, int j)
{
    g_set(g, n, 0.0, NULL);
    if (j >= 0)
        g->v[j] = 1.0;
}

int model_jacobian_covered(const cst_model *m)
{
    if (!m->w || m->w->ml >= 0 || m->w->n_dyn > JAC_MAX_DYN || m->n_drives > 0 || m->host)
        return 0;
    if (m->ix_belt >= 0 || m->load == CST_LOAD_BELT || m->ix_Qmesh >= 0)
        return 0;
    /* a lube flow alone (no sump, no stream limit) leaves the rates as they are */
    if (m->groove || m->limit || m->three_node || m->sump || m->pack_oil || m->drag_varies)
        return 0;
    return m->ix_Td < 0 && m->ix_Tpo < 0 && m->ix_Ts < 0 && m->ix_Qres < 0 && m->ix_Qcooler < 0;
}

/* d(valve_limit(c))/dc: 1 strictly inside [0, supply] */
static double limit_slope(double c, double supply)
{
    return c > 0.0 && c < supply ? 1.0 : 0.0;
}

/* d(pi_output)/d(raw) */
static double pi_slope(int mode)
{
    return mode == PI_FREE ? 1.0 : 0.0;
}

/* the gradient of pi_rate(g, e, u, mode): k_i de, less du / t_track at a limit */
static void pi_rate_grad(grad *out, int n, const pi_gains *g, int mode, const grad *de,
                         const grad *du)
{
    g_set(out, n, g->ki, de);
    if (mode != PI_FREE)
        g_add(out, n, -1.0 / pi_tracking_time(g->kp, g->ki), du);
}

/* d f(x)/dx of a scalar curve by a central difference */
static double central(double (*f)(const void *, double), const void *ctx, double x, double scale)
{
    const double d = 1e-6 * dmax(fabs(x), scale);
    return (f(ctx, x + d) - f(ctx, x - d)) / (2.0 * d);
}

static double motor_torque_at(const void *im, double w)
{
    return induction_torque(im, w);
}

struct htc_at {
    const cst_model *m;
    double F, w; /* the other argument */
};

static double htc_by_force(const void *ctx, double F)
{
    const struct htc_at *h = ctx;
    double f, s;
    return thermal_htc_now(&h->m->htc_src, h->m->m_cell_f, h->m->m_cell_n, F, h->w, &f, &s);
}

static double htc_by_speed(const void *ctx, double w)
{
    const struct htc_at *h = ctx;
    double f, s;
    return thermal_htc_now(&h->m->htc_src, h->m->m_cell_f, h->m->m_cell_n, h->F, w, &f, &s);
}

int model_jacobian(cst_model *m, double t, const alg *a, double *jac)
{
    /* the gradients run over the states the rates depend on, the leading n_dyn
     * (the quadratures' columns are zero) */
    const int n = m->w->n_dyn, n_all = m->w->n;
    const int gear = m->kin == CST_KIN_GEARBOX;
    const int locked = gear && m->m_ring == RING_LOCKED;
    /* every gradient starts at 0: a quantity no state moves keeps it */
    grad wS, wC, wR, wm, T, mu, e_ring, u_ring, h;
    grad p_cmd = {{0}}, p = {{0}}, F_app = {{0}}, cap = {{0}};
    grad tau[3] = {{{0}}}, acc[3] = {{{0}}}, u_mot = {{0}}, e_mot = {{0}};

    /* speeds and temperatures */
    g_state(&wS, n, gear ? m->ix_wS : -1);
    g_state(&wC, n, gear ? m->ix_wC : -1);
    g_state(&wR, n, gear ? m->ix_wR : -1);
    g_set(&wm, n, gearbox_input_speed(m->n12, 1.0), &wS); /* linear, Eq. 3.2 */
    g_state(&T, n, m->ix_T);
    const double slope = P(m, FRICTION_SLOPE);
    g_set(&mu, n, m->has_friction && a->mu > 0.0 ? slope : 0.0, &T);
    g_set(&e_ring, n, 1.0, &wR); /* the reference is the time's alone */
    g_set(&u_ring, n, m->ring_pi.kp, &e_ring); /* the ring PI's raw output, where it acts */
    if (m->ix_Iring >= 0)
        u_ring.v[m->ix_Iring] += 1.0;

    /* the clutch's drive (a command input's is the time's alone) */
    if (m->ctrl == CST_CTRL_PRESSURE_PI && valve_phase(&m->valve, m->anchor, locked) == VALVE_RAMP) {
        const double pi_out = pi_output(a->u_ring, m->ring_pi.lo, m->ring_pi.hi, m->m_rpi);
        g_set(&p_cmd, n, pi_slope(m->m_rpi) * limit_slope(pi_out, m->valve.supply_pressure),
              &u_ring);
    }
    if (model_is_pressure(m)) {
        if (m->ix_p >= 0)
            g_state(&p, n, m->ix_p);
        else
            p = p_cmd;
        g_set(&F_app, n, m->m_eng ? P(m, PISTON_AREA) : 0.0, &p);
    }

    /* motor and load */
    int fixed[3] = {0, 0, 0};
    if (gear) {
        grad tau_m = {{0}};
        if (m->motor == CST_MOTOR_SPEED_SOURCE) {
            fixed[0] = 1;
        } else if (m->motor == CST_MOTOR_INDUCTION) {
            if (induction_on(&m->im, m->anchor))
                g_set(&tau_m, n, central(motor_torque_at, &m->im, a->wm, fabs(m->w_motor) + 1.0),
                      &wm);
        } else if (m->motor == CST_MOTOR_PI) {
            g_set(&e_mot, n, -1.0, &wm); /* e = w_ref - w_input */
            g_set(&u_mot, n, m->motor_pi.kp, &e_mot);
            if (m->ix_Imot >= 0)
                u_mot.v[m->ix_Imot] += 1.0;
            g_set(&tau_m, n, pi_slope(m->m_mpi), &u_mot);
        }
        if (!fixed[0])
            g_set(&tau[0], n, gearbox_sun_torque(m->n12, 1.0), &tau_m); /* Eq. 3.5 */
        if (m->load == CST_LOAD_CONVEYOR) {
            if (m->m_car == CAR_STUCK)
                fixed[1] = 1;
            else
                g_set(&tau[1], n, -m->conv.viscous, &wC);
        }
    }

    /* the clutch */
    if (m->ctrl != CST_CTRL_TORQUE_PI && m->ctrl != CST_CTRL_PRESCRIBED_TORQUE) {
        const double arm = m->clutch.arm;
        g_set(&cap, n, arm * a->F_app, &mu);
        g_add(&cap, n, arm * a->mu, &F_app);
    }
    if (locked) {
        fixed[2] = 1;
    } else if (m->ctrl == CST_CTRL_TORQUE_PI) {
        g_set(&tau[2], n, pi_slope(m->m_rpi), &u_ring);
    } else if (m->ctrl != CST_CTRL_PRESCRIBED_TORQUE) {
        const clutch_law *c = &m->clutch;
        if (c->lockup == CST_LOCKUP_SWITCH) {
            const double th = tanh(a->wR / c->gamma);
            g_set(&tau[2], n, th, &cap);
            g_add(&tau[2], n, a->cap * (1.0 - th * th) / c->gamma, &wR);
        } else {
            g_set(&tau[2], n, m->m_ring == RING_SLIP_NEG ? -1.0 : 1.0, &cap);
        }
        g_add(&tau[2], n, c->beta_v, &wR);
    }

    /* the planetary stage: linear in the free bodies' torques, the held ones'
     * accelerations imposed (and constant); its map by unit solves */
    if (gear) {
        grad out[3] = {{{0}}}; /* a free body's acceleration, a held one's reaction */
        for (int k = 0; k < 3; k++) {
            if (fixed[k])
                continue;
            double tu[3] = {0.0, 0.0, 0.0}, au[3] = {0.0, 0.0, 0.0}, F;
            tu[k] = 1.0;
            if (gearbox_solve(&m->gear, fixed, tu, au, 0.0, &F) != 0)
                return set_error(m, CST_E_STATE, "gearbox over-constrained at t = %.9g s", t);
            for (int i = 0; i < 3; i++)
                g_add(&out[i], n, fixed[i] ? tu[i] : au[i], &tau[k]);
        }
        for (int i = 0; i < 3; i++) {
            if (fixed[i])
                tau[i] = out[i];
            else
                acc[i] = out[i];
        }
    }

    /* the force behind a commanded torque (a pressure's or a prescribed one is above) */
    const int commanded = !model_is_pressure(m) && m->ctrl != CST_CTRL_PRESCRIBED_FORCE;
    if (commanded && !model_has_signal(m, CST_SIG_APPLIED_FORCE) && a->mu * m->clutch.arm > 0.0) {
        const double ma = a->mu * m->clutch.arm, sgn = a->tau[2] >= 0.0 ? 1.0 : -1.0;
        g_set(&F_app, n, sgn / ma, &tau[2]);
        g_add(&F_app, n, -fabs(a->tau[2]) * m->clutch.arm / (ma * ma), &mu);
    }

    /* heat: the clutch power, the HTC now, delayed and lagged, the face */
    grad power, h_in = {{0}}, dT, q_pack;
    g_set(&power, n, a->tau[2], &wR);
    g_add(&power, n, a->wR, &tau[2]);
    if (!m->has_delay && m->htc_src.table) { /* the table at the current state */
        const struct htc_at at = {m, a->F_app, a->wR};
        g_set(&h_in, n, central(htc_by_force, &at, a->F_app, 1.0), &F_app);
        g_add(&h_in, n, central(htc_by_speed, &at, a->wR, 1.0), &wR);
    }
    if (m->has_lag)
        g_state(&h, n, m->ix_h);
    else
        h = h_in;
    const disc_thermal *d = &m->disc;
    const double area = m->disc.area;
    grad q_face;
    g_set(&q_face, n, area * (a->T - a->T_in), &h);
    g_add(&q_face, n, a->h * area, &T); /* T_in is T_amb here, the time's alone */
    g_set(&dT, n, d->phi / d->discs / d->heat_capacity, &power);
    g_add(&dT, n, -d->faces / d->heat_capacity, &q_face);
    g_set(&q_pack, n, d->discs * d->faces, &q_face);
    if (d->phi != 1.0)
        g_add(&q_pack, n, 1.0 - d->phi, &power);

    /* the rates' rows */
    memset(jac, 0, (size_t)n_all * (size_t)n_all * sizeof *jac);
#define ROW(ix, g)                                                                         \
    do {                                                                                   \
        if ((ix) >= 0)                                                                     \
            memcpy(jac + (size_t)(ix) * (size_t)n_all, (g)->v, (size_t)n * sizeof(double)); \
    } while (0)
    if (gear) {
        ROW(m->ix_wS, &acc[0]);
        ROW(m->ix_wC, &acc[1]);
        ROW(m->ix_wR, &acc[2]);
        grad w;
        g_set(&w, n, -a->wS, &tau[0]);
        g_add(&w, n, -a->tau[0], &wS);
        ROW(m->ix_Win, &w);
        g_set(&w, n, -a->wC, &tau[1]);
        g_add(&w, n, -a->tau[1], &wC);
        ROW(m->ix_Wload, &w);
    }
    if (m->ix_Iring >= 0 && a->ring_pi_active) {
        grad r;
        pi_rate_grad(&r, n, &m->ring_pi, m->m_rpi, &e_ring, &u_ring);
        ROW(m->ix_Iring, &r);
    }
    if (m->ix_Imot >= 0) {
        grad r;
        pi_rate_grad(&r, n, &m->motor_pi, m->m_mpi, &e_mot, &u_mot);
        ROW(m->ix_Imot, &r);
    }
    if (m->ix_p >= 0) {
        grad r;
        const double tc = P(m, ACTUATOR_TIME_CONSTANT);
        g_set(&r, n, 1.0 / tc, &p_cmd);
        g_add(&r, n, -1.0 / tc, &p);
        ROW(m->ix_p, &r);
    }
    ROW(m->ix_T, &dT);
    if (m->ix_h >= 0) {
        grad r;
        const double tc = m->m_lag == LAG_RISE ? P(m, HTC_RISE_TIME) : P(m, HTC_FALL_TIME);
        g_set(&r, n, 1.0 / tc, &h_in);
        g_add(&r, n, -1.0 / tc, &h);
        ROW(m->ix_h, &r);
    }
    ROW(m->ix_Q, &power);
    ROW(m->ix_Qcool, &q_pack);
#undef ROW
    return 0;
}

/*
 * The conveyor belt behind the drive pulley (load.model = belt); see
 * cst_belt.h for the element and state layout, docs/model.md section 12 for
 * the equations and their sources.
 *
 * Resistances follow DIN 22101: the main resistance F_H = f L g [m'_R +
 * (2 m'_B + m'_G) cos(delta)] through the hypothetical friction coefficient
 * f, the secondary resistances through the length coefficient C (F_H + F_N =
 * C F_H), the lift F_St = g H m'_G.  Here they are spread over the strands:
 * per metre of carry strand C f g (m'_RO + (m'_B + m'_G) cos delta), per metre
 * of return strand C f g (m'_RU + m'_B cos delta), and the gravity of the
 * belt (and load) along each strand, so that the sums are DIN 22101's.
 *
 * The rigid belt reflects all of it to the carrier (belt_rigid_load) and runs
 * on load.c's conveyor with exact static friction.  The elastic belt
 * (belt_rhs) is a chain of lumped masses and Kelvin-Voigt elements, the
 * lumped-mass model of belt conveyor dynamics (Nordell and Ciozda 1984;
 * Harrison 1983): T = k e + c de/dt per element, m dv/dt = T_ahead - T_behind
 * - R per node, with each node's resistance regularised near standstill.
 */
#include "internal.h"

#include <string.h>

static const double GRAVITY = 9.80665; /* standard gravity [m/s^2] */

/* Elastic belt states: 4N - 1, and the carriage speed of a gravity take-up. */
int belt_state_count(const belt_line *b)
{
    return b->n > 0 ? 4 * b->n - 1 + b->gravity : 0;
}

static int ix_er(int k) { return 4 * k; }
static int ix_ec(int k) { return 4 * k + 1; }
static int ix_vr(int k) { return 4 * (k - 1) + 2; } /* k = 1 .. N-1 */
static int ix_vc(int k) { return 4 * (k - 1) + 3; }
static int ix_tail(const belt_line *b) { return 4 * (b->n - 1) + 2; }
static int ix_xdot(const belt_line *b) { return 4 * (b->n - 1) + 3; }

/* The constants of the belt from the parameter values p (indexed by
 * CST_P_*); w_carrier_nominal is the carrier's speed with the ring held. */
void belt_setup(belt_line *b, const double *p, double w_carrier_nominal)
{
    const double g = GRAVITY;
    b->n = (int)p[CST_P_BELT_ELEMENTS];
    b->drives = (int)p[CST_P_BELT_DRIVES];
    b->gravity = (int)p[CST_P_BELT_TAKEUP] == CST_TAKEUP_GRAVITY;
    b->L = p[CST_P_BELT_LENGTH];
    b->r = p[CST_P_BELT_PULLEY_RADIUS];
    b->l = b->n > 0 ? b->L / b->n : b->L;
    b->sin_d = p[CST_P_BELT_LIFT] / b->L;
    b->cos_d = sqrt(dmax(0.0, 1.0 - b->sin_d * b->sin_d));

    const double mB = p[CST_P_BELT_MASS];
    const double mG = p[CST_P_BELT_LOAD] * p[CST_P_BELT_LOAD_FACTOR];
    const double mRO = p[CST_P_BELT_CARRY_IDLERS], mRU = p[CST_P_BELT_RETURN_IDLERS];
    const double Cf = p[CST_P_BELT_LENGTH_COEFFICIENT] * p[CST_P_BELT_FRICTION_FACTOR];
    b->m_carry = mB + mG + mRO;
    b->m_return = mB + mRU;
    b->R_carry = Cf * g * (mRO + (mB + mG) * b->cos_d);
    b->R_return = Cf * g * (mRU + mB * b->cos_d);
    b->G_carry = (mB + mG) * g * b->sin_d;
    b->G_return = -mB * g * b->sin_d;
    b->F_speed = p[CST_P_BELT_SPEED_RESISTANCE];
    b->kv = b->F_speed / (2.0 * b->L);
    b->kb = p[CST_P_BELT_BREAKAWAY_FACTOR];
    b->v_creep = p[CST_P_BELT_CREEP_SPEED];
    b->v_stribeck = p[CST_P_BELT_STRIBECK_SPEED];

    /* a steel-cord belt stretches about 0.2 % at its working tension, a
     * seventh of its breaking strength (docs/model.md section 12) */
    b->EA = isfinite(p[CST_P_BELT_EA])
                ? p[CST_P_BELT_EA]
                : p[CST_P_BELT_CORD_RATING] * p[CST_P_BELT_WIDTH] / 7.0 / 0.002;
    b->wave_carry = sqrt(b->EA / b->m_carry);
    b->wave_return = sqrt(b->EA / b->m_return);
    /* loss factor eta at the loop's first mode: eta = omega_1 c / k, with
     * omega_1 = 2 pi c_wave / (2 L) on the mean mass per metre */
    const double c_mean = sqrt(b->EA / (0.5 * (b->m_carry + b->m_return)));
    b->tau_d = p[CST_P_BELT_LOSS_FACTOR] / (CST_PI * c_mean / b->L);
    b->k = b->EA / b->l;
    b->c = b->tau_d * b->k;

    b->T0 = 0.5 * p[CST_P_BELT_TAKEUP_FORCE];
    b->F_w = p[CST_P_BELT_TAKEUP_FORCE];
    b->m_c = p[CST_P_BELT_TAKEUP_MASS] + b->F_w / g;
    b->F_f = p[CST_P_BELT_TAKEUP_FRICTION];
    b->J_tail = p[CST_P_BELT_TAIL_PULLEY_INERTIA];
    b->J_drive = p[CST_P_BELT_DRIVE_PULLEY_INERTIA];

    const double half = 0.5 * (b->m_carry + b->m_return) * b->l;
    b->m_head = half;
    b->m_tail = half + b->J_tail / (b->r * b->r);
    b->mass = b->L * (b->m_carry + b->m_return) + b->J_tail / (b->r * b->r);
    b->F_run = b->L * (b->R_carry + b->R_return);
    b->F_run_return = b->L * b->R_return;
    b->F_grav = b->L * (b->G_carry + b->G_return); /* = g H m'_G */

    b->slip_limit = exp(p[CST_P_BELT_PULLEY_FRICTION] * p[CST_P_BELT_WRAP_ANGLE]);
    const double sag = 8.0 * p[CST_P_BELT_SAG_RATIO];
    b->sag_carry = (mB + mG) * g * p[CST_P_BELT_CARRY_SPACING] / sag;
    b->sag_return = mB * g * p[CST_P_BELT_RETURN_SPACING] / sag;
    b->v_nominal = b->r * fabs(w_carrier_nominal);
    /* steady running with the take-up at the tail: the carry strand's tension
     * rises from T_0 at the tail by its resistances and lift to T_1, the return
     * strand's falls from T_2 at the head to T_0; the largest of the ends (T_1
     * but on a decline, where the drive brakes and it is T_2 or T_0) */
    const double T1 = b->T0 + b->L * (b->R_carry + b->kv * b->v_nominal + b->G_carry);
    const double T2 = b->T0 - b->L * (b->R_return + b->kv * b->v_nominal + b->G_return);
    b->T_steady = dmax(T1, dmax(T2, b->T0));
}

/* The rigid belt at the carrier of one of the drives, as load.c's conveyor:
 * inertia [kg m^2] and torques [N m, N m s]. */
void belt_rigid_load(const belt_line *b, double *inertia, double *coulomb, double *viscous,
                     double *gravity, double *breakaway)
{
    const double r = b->r, nd = b->drives;
    *inertia = (b->mass * r * r + b->J_drive) / nd;
    *coulomb = b->F_run * r / nd;
    *viscous = b->F_speed * r * r / nd;
    *gravity = b->F_grav * r / nd;
    *breakaway = b->kb * b->F_run * r / nd;
}

/* Resistance of one node moving at v [N, braking forward]: the running
 * resistance R_run, which rises to kb R_run at standstill (fading over
 * v_stribeck) and passes zero smoothly over v_creep; the speed term; the
 * node's gravity G. */
double belt_node_resistance(const belt_line *b, double R_run, double kv, double G, double v)
{
    /* beyond 20 creep speeds tanh is 1 and beyond 40 Stribeck speeds the
     * static excess below 1e-17 of it: both to double precision */
    const double a = fabs(v);
    const double th = a > 20.0 * b->v_creep ? (v > 0.0 ? 1.0 : -1.0) : tanh(v / b->v_creep);
    const double st = a > 40.0 * b->v_stribeck ? 1.0 : 1.0 + (b->kb - 1.0) * exp(-a / b->v_stribeck);
    return R_run * st * th + kv * v + G;
}

/* The belt at rest (every node at speed v): each free node, the tail and the
 * take-up carriage in equilibrium with gravity, the tensions summing to the
 * take-up force at the tail; the head takes what remains (the lift). */
void belt_rest_state(const belt_line *b, double v, double *yb)
{
    const int n = b->n;
    const double l = b->l;
    const double G_tail = 0.5 * (b->G_carry + b->G_return) * l;
    double Tr = 0.5 * (b->F_w - G_tail), Tc = 0.5 * (b->F_w + G_tail);
    for (int k = n - 1; k >= 0; k--) {
        yb[ix_er(k)] = Tr / b->k;
        yb[ix_ec(k)] = Tc / b->k;
        if (k > 0) {
            yb[ix_vr(k)] = v;
            yb[ix_vc(k)] = v;
            Tr -= b->G_return * l; /* T(r_k) - T(r_{k-1}) = G at rho_k */
            Tc += b->G_carry * l;  /* T(c_{k-1}) - T(c_k) = G at kappa_k */
        }
    }
    yb[ix_tail(b)] = v;
    if (b->gravity)
        yb[ix_xdot(b)] = 0.0;
}

/* Whether a drive turns carry node k (k = N: the tail pulley), and its speed. */
static int pinned(const belt_pins *pin, int k, double *v)
{
    for (int i = 0; pin && i < pin->count; i++)
        if (pin->node[i] == k) {
            *v = pin->v[i];
            return 1;
        }
    return 0;
}

/* the tail node's speed: its state, or the tail drive's pulley */
static double tail_speed(const belt_line *b, const double *yb, const belt_pins *pin)
{
    double v;
    return pinned(pin, b->n, &v) ? v : yb[ix_tail(b)];
}

static double speed_r(const belt_line *b, const double *yb, double v_head, const belt_pins *pin,
                      int k)
{
    return k == 0 ? v_head : (k == b->n ? tail_speed(b, yb, pin) : yb[ix_vr(k)]);
}

/* carry node k's speed: the head, a node a drive turns, a free node, the tail */
static double speed_c(const belt_line *b, const double *yb, double v_head, const belt_pins *pin,
                      int k)
{
    double v;
    if (k == 0)
        return v_head;
    if (k == b->n)
        return tail_speed(b, yb, pin);
    return pin && pinned(pin, k, &v) ? v : yb[ix_vc(k)];
}

/* Speed of node i of the loop in travel order from the head (0 = head,
 * 1 .. N-1 return, N = tail, N+1 .. 2N-1 carry towards the head). */
double belt_speed_at(const belt_line *b, const double *yb, double v_head, const belt_pins *pin,
                     int node)
{
    return node <= b->n ? speed_r(b, yb, v_head, pin, node)
                        : speed_c(b, yb, v_head, pin, 2 * b->n - node);
}

/* The force of the belt on the drive pulley, braking forward [N]: T1 - T2 and
 * the head node's resistance (out->t1, out->t2 and out->head set). */
double belt_head_force(const belt_line *b, const double *yb, double v_head, const belt_pins *pin,
                       belt_forces *out)
{
    const double xd = b->n == 1 && b->gravity ? yb[ix_xdot(b)] : 0.0;
    const double der = speed_r(b, yb, v_head, pin, 1) - v_head + xd;
    const double dec = v_head - speed_c(b, yb, v_head, pin, 1) + xd;
    out->t1 = b->k * yb[ix_ec(0)] + b->c * dec;
    out->t2 = b->k * yb[ix_er(0)] + b->c * der;
    const double R_end = 0.5 * (b->R_carry + b->R_return) * b->l;
    const double G_end = 0.5 * (b->G_carry + b->G_return) * b->l;
    out->head = out->t1 - out->t2 + belt_node_resistance(b, R_end, b->kv * b->l, G_end, v_head);
    return out->head;
}

/* The elastic belt's right-hand side fb (laid out as its states yb) with the
 * head node moving at v_head (the drive pulley's surface); tensions of the
 * elements in T_ret[k] = T(r_k) and T_car[k] = T(c_k). */
int belt_rhs(const belt_line *b, const double *yb, double v_head, const belt_pins *pin,
             double *fb, double *T_ret, double *T_car, belt_forces *out)
{
    const int n = b->n;
    const double l = b->l;
    const double xd = b->gravity ? yb[ix_xdot(b)] : 0.0;
    double p_damp = 0.0, p_res = 0.0;
    for (int k = 0; k < n; k++) {
        const double grow = k == n - 1 ? xd : 0.0; /* the carriage lengthens both tail elements */
        const double der = speed_r(b, yb, v_head, pin, k + 1) - speed_r(b, yb, v_head, pin, k) + grow;
        const double dec = speed_c(b, yb, v_head, pin, k) - speed_c(b, yb, v_head, pin, k + 1) + grow;
        T_ret[k] = b->k * yb[ix_er(k)] + b->c * der;
        T_car[k] = b->k * yb[ix_ec(k)] + b->c * dec;
        p_damp += b->c * (der * der + dec * dec);
        fb[ix_er(k)] = der;
        fb[ix_ec(k)] = dec;
    }
    const double kvl = b->kv * l;
    for (int k = 1; k < n; k++) {
        double vc = yb[ix_vc(k)];
        /* a drive's pulley turns this node: its state is left at rest, its mass is
         * the drive's, its resistance stays the belt's */
        const int driven = pin && pinned(pin, k, &vc);
        const double vr = yb[ix_vr(k)];
        const double Rr = belt_node_resistance(b, b->R_return * l, kvl, b->G_return * l, vr);
        const double Rc = belt_node_resistance(b, b->R_carry * l, kvl, b->G_carry * l, vc);
        fb[ix_vr(k)] = (T_ret[k] - T_ret[k - 1] - Rr) / (b->m_return * l);
        fb[ix_vc(k)] = driven ? 0.0 : (T_car[k - 1] - T_car[k] - Rc) / (b->m_carry * l);
        p_res += Rr * vr + Rc * vc;
    }
    const double R_end = 0.5 * (b->R_carry + b->R_return) * l;
    const double G_end = 0.5 * (b->G_carry + b->G_return) * l;
    double vt = yb[ix_tail(b)];
    const int tail_driven = pinned(pin, n, &vt);
    const double Rt = belt_node_resistance(b, R_end, kvl, G_end, vt);
    /* a tail drive turns the tail pulley: the node's state is left at rest */
    fb[ix_tail(b)] = tail_driven ? 0.0 : (T_car[n - 1] - T_ret[n - 1] - Rt) / b->m_tail;
    const double Rh = belt_node_resistance(b, R_end, kvl, G_end, v_head);
    p_res += Rt * vt + Rh * v_head;
    double p_fric = 0.0;
    if (b->gravity) {
        const double Ff = b->F_f > 0.0 ? b->F_f * tanh(xd / b->v_creep) : 0.0;
        fb[ix_xdot(b)] = (b->F_w - T_ret[n - 1] - T_car[n - 1] - Ff) / b->m_c;
        p_fric = Ff * xd;
    }
    out->t1 = T_car[0];
    out->t2 = T_ret[0];
    out->head = T_car[0] - T_ret[0] + Rh;
    out->p_res = p_res;
    out->p_damp = p_damp;
    out->p_fric = p_fric;
    out->v_tail = vt;
    out->xdot = xd;
    return 0;
}

/* dR/dv of belt_node_resistance, the derivative of the function as written
 * (its tanh and its static excess cut off at the same speeds) [N s/m] */
static double node_resistance_slope(const belt_line *b, double R_run, double kv, double v)
{
    const double a = fabs(v);
    double th = v > 0.0 ? 1.0 : -1.0, dth = 0.0;
    if (!(a > 20.0 * b->v_creep)) {
        th = tanh(v / b->v_creep);
        dth = (1.0 - th * th) / b->v_creep;
    }
    double st = 1.0, dst = 0.0;
    if (!(a > 40.0 * b->v_stribeck)) {
        const double e = (b->kb - 1.0) * exp(-a / b->v_stribeck);
        st = 1.0 + e;
        dst = -e / b->v_stribeck * (v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : 0.0));
    }
    return R_run * (dst * th + st * dth) + kv;
}

/* A speed difference or tension as a linear form of the belt's states: up to
 * four (state, coefficient) pairs, state -1 being the head node's speed. */
typedef struct lin {
    int n, ix[4];
    double c[4];
} lin;

enum { HEAD = -1, NONE = -2 };

static void lin_add(lin *f, int ix, double c)
{
    if (ix == NONE)
        return;
    f->ix[f->n] = ix;
    f->c[f->n++] = c;
}

/* the state of return (carry) node k's speed: the head, a free node, the tail */
static int node_state(const belt_line *b, int k, int carry)
{
    if (k == 0)
        return HEAD;
    if (k == b->n)
        return ix_tail(b);
    return carry ? ix_vc(k) : ix_vr(k);
}

/* element k's tension, return or carry strand: k e + c (speed difference) */
static lin element_tension(const belt_line *b, int k, int carry)
{
    lin t = {0, {0}, {0}};
    lin_add(&t, carry ? ix_ec(k) : ix_er(k), b->k);
    const double s = carry ? -1.0 : 1.0; /* return: v(k+1) - v(k); carry: v(k) - v(k+1) */
    lin_add(&t, node_state(b, k + 1, carry), s * b->c);
    lin_add(&t, node_state(b, k, carry), -s * b->c);
    if (k == b->n - 1 && b->gravity)
        lin_add(&t, ix_xdot(b), b->c);
    return t;
}

/* row i of the band gets scale * form; the head's coefficients go to head[i]
 * (only rows 0 .. 3 reach the head node: cst_belt.h's BELT_COUPLING) */
static void add_row(double *bj, int ml, int mu, int i, const lin *f, double scale, double *head)
{
    const int wd = ml + mu + 1;
    for (int q = 0; q < f->n; q++) {
        if (f->ix[q] == HEAD) {
            if (i < BELT_COUPLING)
                head[i] += scale * f->c[q];
        } else
            bj[(size_t)i * (size_t)wd + (size_t)(f->ix[q] - i + ml)] += scale * f->c[q];
    }
}

/* The Jacobian of belt_rhs (a free tail node) with respect to the belt's states,
 * added into the band bj of bandwidths ml, mu (row i's entry (i, j) at
 * bj[i (ml + mu + 1) + j - i + ml], ml and mu at least BELT_BAND_LOWER and
 * BELT_BAND_UPPER), and with respect to the head node's speed into head[0 ..
 * 3] (only the first four rows depend on it; head zeroed here). */
void belt_band_jacobian(const belt_line *b, const double *yb, double *bj, int ml, int mu,
                        double *head)
{
    const int n = b->n, wd = ml + mu + 1;
    const double l = b->l, kvl = b->kv * l;
    for (int i = 0; i < BELT_COUPLING; i++)
        head[i] = 0.0;
    for (int k = 0; k < n; k++) {
        /* de/dt of both elements: their speed differences (the tension's c part / c) */
        for (int carry = 0; carry < 2; carry++) {
            lin t = element_tension(b, k, carry);
            const int row = carry ? ix_ec(k) : ix_er(k);
            for (int q = 0; q < t.n; q++) /* drop the k e term: de/dt = speed difference */
                if (t.ix[q] == row)
                    t.c[q] = 0.0;
            add_row(bj, ml, mu, row, &t, 1.0 / b->c, head);
        }
    }
    for (int k = 1; k < n; k++) {
        const lin tr1 = element_tension(b, k, 0), tr0 = element_tension(b, k - 1, 0);
        const lin tc0 = element_tension(b, k - 1, 1), tc1 = element_tension(b, k, 1);
        const int rr = ix_vr(k), rc = ix_vc(k);
        const double mr = 1.0 / (b->m_return * l), mc = 1.0 / (b->m_carry * l);
        add_row(bj, ml, mu, rr, &tr1, mr, head);
        add_row(bj, ml, mu, rr, &tr0, -mr, head);
        add_row(bj, ml, mu, rc, &tc0, mc, head);
        add_row(bj, ml, mu, rc, &tc1, -mc, head);
        bj[(size_t)rr * (size_t)wd + (size_t)ml] -=
            node_resistance_slope(b, b->R_return * l, kvl, yb[rr]) * mr;
        bj[(size_t)rc * (size_t)wd + (size_t)ml] -=
            node_resistance_slope(b, b->R_carry * l, kvl, yb[rc]) * mc;
    }
    const double R_end = 0.5 * (b->R_carry + b->R_return) * l;
    const int it = ix_tail(b);
    const lin tcn = element_tension(b, n - 1, 1), trn = element_tension(b, n - 1, 0);
    add_row(bj, ml, mu, it, &tcn, 1.0 / b->m_tail, head);
    add_row(bj, ml, mu, it, &trn, -1.0 / b->m_tail, head);
    bj[(size_t)it * (size_t)wd + (size_t)ml] -=
        node_resistance_slope(b, R_end, kvl, yb[it]) / b->m_tail;
    if (b->gravity) {
        const int ix = ix_xdot(b);
        add_row(bj, ml, mu, ix, &tcn, -1.0 / b->m_c, head);
        add_row(bj, ml, mu, ix, &trn, -1.0 / b->m_c, head);
        if (b->F_f > 0.0) {
            const double th = tanh(yb[ix] / b->v_creep);
            bj[(size_t)ix * (size_t)wd + (size_t)ml] -=
                b->F_f * (1.0 - th * th) / b->v_creep / b->m_c;
        }
    }
}

/* The gradients of the belt's powers (belt_rhs's out->p_res, p_damp, p_fric)
 * for a free tail (no pins), the rows of their quadratures in the Jacobian:
 * with respect to the belt's states into g[0], g[1], g[2] (belt_state_count
 * entries each, zeroed here) and to the head node's speed into head[0 .. 2].
 *   p_res  = sum over the nodes of R(v) v:   d/dv = R(v) + v dR/dv
 *   p_damp = sum over the elements of c dv^2: d = 2 dv d(dv), dv the element's
 *            speed difference, a linear form of the node speeds (and the carriage's)
 *   p_fric = F_f tanh(x'/v_creep) x':        d/dx' = F_f [tanh + x' (1 - tanh^2)/v_creep] */
void belt_power_gradients(const belt_line *b, const double *yb, double v_head, double *const g[3],
                          double head[3])
{
    const int n = b->n, ns = belt_state_count(b);
    const double l = b->l, kvl = b->kv * l;
    for (int q = 0; q < 3; q++) {
        memset(g[q], 0, (size_t)ns * sizeof(double));
        head[q] = 0.0;
    }
    /* p_res: each node's R(v) + v R'(v) */
    for (int k = 1; k < n; k++) {
        const double vr = yb[ix_vr(k)], vc = yb[ix_vc(k)];
        g[0][ix_vr(k)] =
            belt_node_resistance(b, b->R_return * l, kvl, b->G_return * l, vr) +
            vr * node_resistance_slope(b, b->R_return * l, kvl, vr);
        g[0][ix_vc(k)] = belt_node_resistance(b, b->R_carry * l, kvl, b->G_carry * l, vc) +
                         vc * node_resistance_slope(b, b->R_carry * l, kvl, vc);
    }
    const double R_end = 0.5 * (b->R_carry + b->R_return) * l;
    const double G_end = 0.5 * (b->G_carry + b->G_return) * l;
    const double vt = yb[ix_tail(b)];
    g[0][ix_tail(b)] = belt_node_resistance(b, R_end, kvl, G_end, vt) +
                       vt * node_resistance_slope(b, R_end, kvl, vt);
    head[0] = belt_node_resistance(b, R_end, kvl, G_end, v_head) +
              v_head * node_resistance_slope(b, R_end, kvl, v_head);
    /* p_damp: 2 dv times the form of dv (the element's tension form without its
     * k e term, over c) */
    const double xd = b->gravity ? yb[ix_xdot(b)] : 0.0;
    for (int k = 0; k < n; k++) {
        const double grow = k == n - 1 ? xd : 0.0;
        const double dv[2] = {
            speed_r(b, yb, v_head, NULL, k + 1) - speed_r(b, yb, v_head, NULL, k) + grow,
            speed_c(b, yb, v_head, NULL, k) - speed_c(b, yb, v_head, NULL, k + 1) + grow};
        for (int carry = 0; carry < 2; carry++) {
            const lin t = element_tension(b, k, carry);
            const int e_ix = carry ? ix_ec(k) : ix_er(k);
            for (int q = 0; q < t.n; q++) {
                if (t.ix[q] == e_ix)
                    continue;
                const double d = 2.0 * dv[carry] * t.c[q];
                if (t.ix[q] == HEAD)
                    head[1] += d;
                else
                    g[1][t.ix[q]] += d;
            }
        }
    }
    /* p_fric */
    if (b->gravity && b->F_f > 0.0) {
        const double th = tanh(xd / b->v_creep);
        g[2][ix_xdot(b)] = b->F_f * (th + xd * (1.0 - th * th) / b->v_creep);
    }
}

/* sum of k e^2 / 2 over the elements [J] */
double belt_strain_energy(const belt_line *b, const double *yb)
{
    double s = 0.0;
    for (int k = 0; k < b->n; k++)
        s += yb[ix_er(k)] * yb[ix_er(k)] + yb[ix_ec(k)] * yb[ix_ec(k)];
    return 0.5 * b->k * s;
}

/* The tensions either side of a drive's pulley at node k of the carry strand
 * (1 .. N-1; N: the tail pulley) [N]: t_in of the element arriving (at the tail
 * the return strand's r_(N-1), on the carry strand c_k from the tail's side),
 * t_out of the element leaving (c_(N-1) at the tail, c_(k-1) towards the head),
 * the pulley turning at its pinned speed (*v, for its node's resistance). */
void belt_node_tensions(const belt_line *b, const double *yb, double v_head, const belt_pins *pin,
                        int k, double *t_in, double *t_out, double *v)
{
    const int n = b->n;
    const double xd = b->gravity ? yb[ix_xdot(b)] : 0.0;
    *v = k == n ? yb[ix_tail(b)] : yb[ix_vc(k)]; /* the pulley's, if pinned */
    pinned(pin, k, v);
    if (k == n) {
        const double der = *v - speed_r(b, yb, v_head, pin, n - 1) + xd;
        const double dec = speed_c(b, yb, v_head, pin, n - 1) - *v + xd;
        *t_in = b->k * yb[ix_er(n - 1)] + b->c * der;
        *t_out = b->k * yb[ix_ec(n - 1)] + b->c * dec;
        return;
    }
    /* c_k runs from node k + 1 to node k, c_(k-1) from node k on towards the head */
    const double in = *v - speed_c(b, yb, v_head, pin, k + 1) + (k == n - 1 ? xd : 0.0);
    const double out = speed_c(b, yb, v_head, pin, k - 1) - *v;
    *t_in = b->k * yb[ix_ec(k)] + b->c * in;
    *t_out = b->k * yb[ix_ec(k - 1)] + b->c * out;
}

/* The force of the belt on a drive's pulley at node k of the carry strand
 * (1 .. N-1; N: the tail pulley), braking forward [N]: the tight side (the
 * element arriving: at the tail the return strand's, on the carry strand the
 * one from the tail's side) less the slack side (the element leaving) and the
 * node's resistance, the pulley turning at its pinned speed. */
double belt_node_force(const belt_line *b, const double *yb, double v_head, const belt_pins *pin,
                       int k)
{
    const double l = b->l;
    double t_in, t_out, v;
    belt_node_tensions(b, yb, v_head, pin, k, &t_in, &t_out, &v);
    if (k == b->n) {
        const double R_end = 0.5 * (b->R_carry + b->R_return) * l;
        const double G_end = 0.5 * (b->G_carry + b->G_return) * l;
        return t_in - t_out + belt_node_resistance(b, R_end, b->kv * l, G_end, v);
    }
    return t_in - t_out + belt_node_resistance(b, b->R_carry * l, b->kv * l, b->G_carry * l, v);
}

/* The tight and slack side of a pulley whose belt arrives at t_in and leaves
 * at t_out: while t_in >= t_out the pulley's friction pulls the belt forward
 * (it drives, the arriving side is tight), else it holds the belt back (it
 * brakes, the leaving side is tight). */
void belt_pulley_sides(double t_in, double t_out, double *t1, double *t2)
{
    const int drives = t_in >= t_out;
    *t1 = drives ? t_in : t_out;
    *t2 = drives ? t_out : t_in;
}

/* kinetic energy of the free nodes, the tail and the carriage [J]; the head
 * node's is the carrier's, and so is a node's that a drive turns */
double belt_kinetic_energy(const belt_line *b, const double *yb, const belt_pins *pin)
{
    double sr = 0.0, sc = 0.0, v;
    for (int k = 1; k < b->n; k++) {
        sr += yb[ix_vr(k)] * yb[ix_vr(k)];
        if (!(pin && pinned(pin, k, &v)))
            sc += yb[ix_vc(k)] * yb[ix_vc(k)];
    }
    const double vt = pinned(pin, b->n, &v) ? 0.0 : yb[ix_tail(b)];
    double e = 0.5 * b->l * (b->m_return * sr + b->m_carry * sc) + 0.5 * b->m_tail * vt * vt;
    if (b->gravity)
        e += 0.5 * b->m_c * yb[ix_xdot(b)] * yb[ix_xdot(b)];
    return e;
}

/* The rigid belt's tensions at the drive pulley: the slack side at the
 * take-up tension less the return strand's resistance while the belt moves
 * (docs/model.md section 12), the tight side the drive force above it. */
void belt_rigid_tensions(const belt_line *b, double drive_force, double v, int moving,
                         double *t1, double *t2)
{
    const double run = moving ? (v >= 0.0 ? 1.0 : -1.0) * b->F_run_return : 0.0;
    *t2 = b->T0 - run - 0.5 * b->F_speed * v - b->L * b->G_return;
    *t1 = *t2 + drive_force;
}

/* Euler-Eytelwein: the friction force the drive pulley has left, T2 e^(mu theta) - T1
 * [N]; < 0 where the belt slips on it */
double belt_slip_margin(const belt_line *b, double t1, double t2)
{
    return belt_capstan_margin(b->slip_limit, t1, t2);
}

/* Euler-Eytelwein on a pulley of slip limit e^(mu theta) = limit: T2 limit - T1 [N] */
double belt_capstan_margin(double limit, double t1, double t2)
{
    return t2 * limit - t1;
}

/* The largest tension of steady running at v_nominal with the drive force on
 * several pulleys (docs/model.md section 14, (D8)): the head pulley's drives at
 * head_share and the pulleys at carry nodes node[i] (N: the tail pulley) at
 * share[i], all sharing the whole belt's resistance F_run + F_grav + F_speed v
 * in proportion.  The belt as a continuum (the resistance spread along the
 * strands), the take-up at the tail holding the two tail tensions' sum at
 * 2 T_0: the tension grows along the travel by the strand's resistance per
 * metre and drops by each pulley's force; it is largest at one of the
 * pulleys' sides. */
double belt_steady_max_tension(const belt_line *b, double head_share, int count, const int *node,
                               const double *share)
{
    const double v = b->v_nominal;
    const double total = b->F_run + b->F_grav + b->F_speed * v;
    double sum = head_share;
    for (int i = 0; i < count; i++)
        sum += share[i];
    const double unit = total / sum;
    const double q_c = b->R_carry + b->kv * v + b->G_carry; /* per metre of each strand */
    const double q_r = b->R_return + b->kv * v + b->G_return;
    double F_tail = 0.0;
    for (int i = 0; i < count; i++)
        if (node[i] == b->n)
            F_tail = share[i] * unit;
    /* the return strand arrives at the tail pulley, the carry strand leaves it */
    const double tr_tail = b->T0 + 0.5 * F_tail, tc_tail = b->T0 - 0.5 * F_tail;
    double hi = dmax(tr_tail, tr_tail - b->L * q_r); /* the return strand's ends: tail, head (T2) */
    /* along the carry strand from the tail to the head, through the pulleys on it in turn */
    double T = tc_tail, x = b->L;
    hi = dmax(hi, T);
    for (int k = b->n - 1; k >= 1; k--)
        for (int i = 0; i < count; i++)
            if (node[i] == k) {
                const double xk = k * b->l;
                T += (x - xk) * q_c; /* arriving at the pulley */
                hi = dmax(hi, T);
                T -= share[i] * unit; /* leaving it */
                hi = dmax(hi, T);
                x = xk;
            }
    return dmax(hi, T + x * q_c); /* T1 at the head */
}

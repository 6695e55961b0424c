/*
 * Initialisation of a model (cst_initialize), in named stages:
 *
 *   read_settings     the enumerations: kinematics, clutch control, motor, load, ...
 *   (validate)        every problem of the setup, the first one reported
 *   model_derive      the components' constants from the parameters
 *   lay_out_state     which states exist and where; solver, history and breakpoints
 *   initial_state     speeds, pressure, temperature and the discrete modes at t0
 *   seed_htc          the HTC table's cells, the delay's history and the lag at t0
 *   bumpless_start    PI integrators that hold the initial torques
 *   set_error_scales  each state's nominal magnitude for the error control
 *   start             hand the initial state to the solver, note the run's start
 */
#include "internal.h"

#include <stdlib.h>
#include <string.h>

static void read_settings(cst_model *m)
{
    m->kin = (int)P(m, KINEMATICS);
    m->ctrl = (int)P(m, CLUTCH_CONTROL);
    m->motor = (int)P(m, MOTOR_MODEL);
    m->load = (int)P(m, LOAD_MODEL);
    m->lockup = (int)P(m, LOCKUP_MODEL);
    m->map_scaling = (int)P(m, HTC_MAP_SCALING);
}

/* ---- derived constants ------------------------------------------------------- */
/* Derived values live beside the parameters, never in them, so that a model
 * initialised again after a parameter change starts afresh.  They are derived
 * again whenever a tunable parameter changes during a run. */

/* clutch torque law, Eqs. 4.1-4.8 */
static void derive_clutch(cst_model *m, int features)
{
    clutch_law *c = &m->clutch;
    if (features & CST_NEED_OIL)
        c->beta_v = cst_viscous_drag_from_oil(P(m, FRICTION_SURFACES), P(m, OIL_VISCOSITY),
                                              P(m, OIL_DENSITY), P(m, OUTER_RADIUS),
                                              P(m, INNER_RADIUS), P(m, PLATE_CLEARANCE));
    else
        c->beta_v = isfinite(P(m, VISCOUS_DRAG)) ? P(m, VISCOUS_DRAG) : 0.0;
    m->has_friction = isfinite(P(m, FRICTION_SLOPE)) && isfinite(P(m, FRICTION_OFFSET));
    c->R_e = cst_effective_radius(P(m, OUTER_RADIUS), P(m, INNER_RADIUS));
    c->arm = (features & CST_NEED_FRICTION) ? c->R_e * P(m, FRICTION_SURFACES) : 0.0;
    c->gamma = P(m, SLIP_SMOOTHING);
    c->lockup = m->lockup;
}

/* disc heat balance and HTC, Eqs. 4.9-4.14 */
static void derive_thermal(cst_model *m)
{
    m->use_table = isnan(P(m, HTC));
    m->has_lag = P(m, HTC_RISE_TIME) > 0.0;
    m->delay = P(m, HTC_DELAY);
    m->has_delay = m->delay > 0.0;
    disc_thermal *d = &m->disc;
    d->area = clutch_friction_area(P(m, OUTER_RADIUS), P(m, INNER_RADIUS));
    d->heat_capacity = thermal_heat_capacity(P(m, SEPARATOR_DENSITY), d->area,
                                             P(m, SEPARATOR_THICKNESS),
                                             P(m, SEPARATOR_HEAT_CAPACITY));
    d->discs = P(m, SEPARATOR_DISCS);
    htc_source *h = &m->htc_src;
    h->table = m->use_table ? &m->htc : NULL;
    h->constant = P(m, HTC);
    h->scale = P(m, HTC_SCALE);
    h->equivalent = m->map_scaling == CST_HTC_MAP_EQUIVALENT;
    h->area = d->area;
    h->R_e = m->clutch.R_e;
    h->ref_area = P(m, REFERENCE_AREA);
    h->ref_radius = P(m, REFERENCE_RADIUS);
}

/* valve sequence, controllers and conveyor (thesis Ch. 5) */
static void derive_control(cst_model *m)
{
    valve_sequence *v = &m->valve;
    v->fill_time = P(m, FILL_TIME);
    v->ramp_start = P(m, RAMP_START);
    v->release_time = P(m, RELEASE_TIME);
    v->fill_pressure = P(m, FILL_PRESSURE);
    v->supply_pressure = P(m, SUPPLY_PRESSURE);
    v->lockup_pressure =
        isnan(P(m, LOCKUP_PRESSURE)) ? P(m, SUPPLY_PRESSURE) : P(m, LOCKUP_PRESSURE);
    if (m->ctrl == CST_CTRL_TORQUE_PI)
        m->ring_pi = (pi_gains){P(m, TORQUE_KP), P(m, TORQUE_KI), 0.0, P(m, MAX_CLUTCH_TORQUE)};
    else
        m->ring_pi = (pi_gains){P(m, PRESSURE_KP), P(m, PRESSURE_KI), 0.0, P(m, SUPPLY_PRESSURE)};
    const double limit = P(m, MOTOR_TORQUE_LIMIT);
    m->motor_pi = (pi_gains){P(m, MOTOR_KP), P(m, MOTOR_KI), -limit, limit};
    m->conv = (conveyor){P(m, LOAD_GRAVITY_TORQUE), P(m, LOAD_COULOMB_TORQUE), P(m, LOAD_VISCOUS),
                         P(m, LOAD_BREAKAWAY_TORQUE)};
}

/* planetary stage and input gear pair, Eqs. 3.1-3.9; the motor's and the
 * conveyor's inertias are reflected into J_S and J_C */
static void derive_gearbox(cst_model *m)
{
    if (m->kin != CST_KIN_GEARBOX) {
        m->n12 = 1.0;
        m->w_motor = 0.0;
        m->w_ring_free = 0.0;
        return;
    }
    m->n12 = P(m, SECONDARY_GEAR_TEETH) / P(m, INPUT_GEAR_TEETH);
    const double r_R = P(m, RING_RADIUS);
    const double r_S = r_R * P(m, SUN_TEETH) / P(m, RING_TEETH);
    m->alpha = r_S / r_R; /* Eq. 3.3 */
    const double J[3] = {P(m, SUN_INERTIA) + P(m, MOTOR_INERTIA) * m->n12 * m->n12,
                         P(m, CARRIER_INERTIA) + P(m, LOAD_INERTIA), P(m, RING_INERTIA)};
    gearbox_setup(&m->gear, J, r_S, r_R);
    m->w_motor = P(m, MOTOR_SPEED);
    m->w_ring_free = gearbox_free_ring_speed(m->alpha, m->n12, m->w_motor);
}

void model_derive(cst_model *m)
{
    const int features = model_features(m);
    derive_clutch(m, features);
    derive_thermal(m);
    derive_control(m);
    derive_gearbox(m);
}

/* The derived quantities of cstsim_derived.def, as the run uses them. */
int cst_get_derived(const cst_model *m, double *out)
{
    if (!m->initialized)
        return CST_E_STATE;
    for (int i = 0; i < CST_NUM_DERIVED; i++)
        out[i] = NAN;
    const int features = model_features(m);
    out[CST_D_EFFECTIVE_RADIUS] = m->clutch.R_e;
    out[CST_D_FRICTION_AREA] = m->disc.area;
    if (features & CST_NEED_FRICTION)
        out[CST_D_FRICTION_ARM] = m->clutch.arm;
    out[CST_D_VISCOUS_DRAG] = m->clutch.beta_v;
    out[CST_D_SEPARATOR_VOLUME] = m->disc.area * P(m, SEPARATOR_THICKNESS);
    out[CST_D_DISC_HEAT_CAPACITY] = m->disc.heat_capacity;
    if (features & CST_NEED_PRESSURE)
        out[CST_D_TOUCH_POINT_PRESSURE] = P(m, RETURN_SPRING_FORCE) / P(m, PISTON_AREA);
    if (m->ctrl == CST_CTRL_PRESSURE_PI)
        out[CST_D_LOCKUP_PRESSURE] = m->valve.lockup_pressure;
    if (m->kin != CST_KIN_GEARBOX)
        return 0;
    out[CST_D_INPUT_RATIO] = m->n12;
    out[CST_D_GEAR_RATIO] = m->alpha;
    out[CST_D_SUN_RADIUS] = -m->gear.K[0];
    out[CST_D_SUN_SIDE_INERTIA] = m->gear.J[0];
    out[CST_D_CARRIER_SIDE_INERTIA] = m->gear.J[1];
    out[CST_D_FREE_RING_SPEED] = m->w_ring_free;
    replay_torque_ratios(m, &out[CST_D_CLUTCH_TORQUE_RATIO], &out[CST_D_LOAD_TORQUE_RATIO]);
    return 0;
}

/* ---- state layout ---------------------------------------------------------------- */

/* Which states the configuration has, in the order of model.c's header (the
 * quadratures last, as the solver needs them); then the solver's workspace,
 * the delay's history and the breakpoints, all allocated here and nowhere
 * during a run. */
static int lay_out_state(cst_model *m)
{
    const int gear = m->kin == CST_KIN_GEARBOX;
    int n = 0;
    m->ix_wS = m->ix_wC = m->ix_wR = m->ix_Iring = m->ix_Imot = m->ix_p = m->ix_h = -1;
    m->ix_Win = m->ix_Wload = -1;
    if (gear) {
        m->ix_wS = n++;
        m->ix_wC = n++;
        m->ix_wR = n++;
    }
    if (m->ctrl == CST_CTRL_TORQUE_PI || m->ctrl == CST_CTRL_PRESSURE_PI)
        m->ix_Iring = n++;
    if (gear && m->motor == CST_MOTOR_PI)
        m->ix_Imot = n++;
    if (model_is_pressure(m) && P(m, ACTUATOR_TIME_CONSTANT) > 0.0)
        m->ix_p = n++;
    m->ix_T = n++;
    if (m->has_lag)
        m->ix_h = n++;
    m->ix_Q = n++;
    m->ix_Qcool = n++;
    if (gear) {
        m->ix_Win = n++;
        m->ix_Wload = n++;
    }
    m->n = n;

    ros_destroy(m->w);
    free(m->scratch);
    m->w = ros_create(n, N_EV);
    m->scratch = calloc((size_t)n, sizeof(double));
    if (!m->w || !m->scratch)
        return set_error(m, CST_E_MEMORY, "out of memory");
    m->w->err = m->err;
    m->w->err_size = (int)sizeof m->err;
    m->w->rtol = m->rtol;
    m->w->fixed_step = m->fixed_step;
    m->w->max_step = m->max_step;
    m->w->max_steps = m->step_budget;
    if (m->has_delay && !(m->max_step > 0.0 && m->max_step <= m->delay)) {
        /* the method of steps: no step longer than the delay */
        m->w->max_step = m->delay;
        m->w->max_step_is = "HTC delay (thermal.htc_delay), which caps the step,";
    }
    if (m->has_delay && !m->hist.t) {
        m->hist.cap = CST_HISTORY_CAP;
        m->hist.t = malloc(CST_HISTORY_CAP * sizeof(double));
        m->hist.v = malloc(CST_HISTORY_CAP * sizeof(double));
        if (!m->hist.t || !m->hist.v)
            return set_error(m, CST_E_MEMORY, "out of memory");
    }
    m->ndbp = 0;
    return model_build_breakpoints(m);
}

/* ---- initial state ------------------------------------------------------------------- */

/* the slip speed at the start: the ring's, or the prescribed one */
static double initial_slip(const cst_model *m, double t0, const double *y)
{
    return m->kin == CST_KIN_GEARBOX ? y[m->ix_wR] : model_signal(m, CST_SIG_SLIP_SPEED, t0);
}

/* The motor at speed (Eq. 3.2), the carrier at its initial speed, the ring
 * from Eq. 3.1; the initial pressure and temperature; the discrete modes that
 * go with them, and the run's bookkeeping cleared. */
static void initial_state(cst_model *m, double t0, double *y)
{
    memset(y, 0, (size_t)m->n * sizeof(double));
    m->anchor = t0;
    const int gear = m->kin == CST_KIN_GEARBOX;
    if (gear) {
        const double wS = gearbox_sun_speed(m->n12, m->w_motor);
        const double wC = P(m, INITIAL_CARRIER_SPEED);
        y[m->ix_wS] = wS;
        y[m->ix_wC] = wC;
        y[m->ix_wR] = gearbox_ring_speed(m->alpha, wS, wC);
    }
    if (m->ix_p >= 0)
        y[m->ix_p] = P(m, INITIAL_PRESSURE);
    const double Tamb0 = model_has_signal(m, CST_SIG_AMBIENT_TEMPERATURE)
                             ? model_signal(m, CST_SIG_AMBIENT_TEMPERATURE, t0)
                             : P(m, AMBIENT_TEMPERATURE);
    y[m->ix_T] = isnan(P(m, INITIAL_TEMPERATURE)) ? Tamb0 : P(m, INITIAL_TEMPERATURE);

    m->m_ring = initial_slip(m, t0, y) < 0.0 ? RING_SLIP_NEG : RING_SLIP_POS;
    m->m_car = CAR_FREE;
    if (gear && m->load == CST_LOAD_CONVEYOR)
        m->m_car = load_conveyor_initial_mode(y[m->ix_wC]);
    m->m_rpi = m->m_mpi = PI_FREE;
    m->m_eng = 0;
    m->m_lag = LAG_RISE;
    m->m_trend = TREND_UP;
    m->m_cell_f = m->m_cell_n = 0;
    m->nev = 0;
    m->lockup_t = m->breakaway_t = m->edge_t = NAN;
    m->acct_t = t0;
    m->slip_dur = m->edge_dur = 0.0;
}

/* The table value at t0 gives the grid cells, seeds the delay history and
 * starts the lag. */
static int seed_htc(cst_model *m, double t0, double *y)
{
    alg a;
    const int delayed = m->has_delay;
    m->has_delay = 0;
    int rc = model_eval(m, t0, y, &a);
    if (!rc && m->use_table) {
        m->m_cell_f = htc_cell(m->htc.force, m->htc.nf, a.F_lk);
        m->m_cell_n = htc_cell(m->htc.speed, m->htc.nn, a.n_lk);
        rc = model_eval(m, t0, y, &a);
    }
    m->has_delay = delayed;
    if (rc)
        return rc;
    if (delayed) {
        history_reset(&m->hist, m->delay / 4096.0);
        history_append(&m->hist, t0, a.h_now, t0 - 1.0, 1);
    }
    if (m->ix_h >= 0)
        y[m->ix_h] = a.h_now;
    return 0;
}

/* Bumpless start: the integrators of the motor PI and of the torque PI hold
 * the torques of the initial state, which the model gives with the sun held
 * (and, for the torque PI, the ring held). */
static int bumpless_start(cst_model *m, double t0, double *y)
{
    if (m->ix_Imot < 0 && m->ctrl != CST_CTRL_TORQUE_PI)
        return 0;
    const int motor = m->motor, ring = m->m_ring;
    m->motor = CST_MOTOR_SPEED_SOURCE;
    if (m->ctrl == CST_CTRL_TORQUE_PI)
        m->m_ring = RING_LOCKED;
    alg a;
    int rc = model_eval(m, t0, y, &a);
    m->motor = motor;
    m->m_ring = ring;
    if (rc)
        return rc;
    if (m->ix_Imot >= 0)
        y[m->ix_Imot] = pi_bumpless_integrator(&m->motor_pi, gearbox_input_torque(m->n12, a.tau[0]),
                                               m->w_motor - a.wm);
    if (m->ctrl == CST_CTRL_TORQUE_PI)
        y[m->ix_Iring] = pi_bumpless_integrator(&m->ring_pi, a.tau[2], a.e_ring);
    /* the torques changed, and with them the force behind the HTC */
    if ((rc = seed_htc(m, t0, y)) || (rc = model_settle_modes(m, t0, y, 0)))
        return rc;
    return 0;
}

/* Nominal magnitude of each state, atol_i = rtol * scale_i: speeds on the
 * motor's, integrators on their limits, energies on the largest power at the
 * start; the quadratures' Jacobian columns are known to be zero.  *a is the
 * model at the start. */
static int set_error_scales(cst_model *m, double t0, const double *y, alg *a)
{
    const int rc = model_eval(m, t0, y, a);
    if (rc)
        return rc;
    const int gear = m->kin == CST_KIN_GEARBOX;
    const double ws = dmax(dmax(fabs(m->w_motor / m->n12), fabs(initial_slip(m, t0, y))), 1e-3);
    double ps = dmax(fabs(a->power), 1.0);
    if (gear) {
        ps = dmax(ps, fabs(a->tau[0] * a->wS));
        if (m->motor == CST_MOTOR_PI)
            ps = dmax(ps, P(m, MOTOR_TORQUE_LIMIT) * m->w_motor);
    }
    double *sc = m->w->scale;
    for (int i = 0; i < m->n; i++)
        sc[i] = 1.0;
    if (gear)
        sc[m->ix_wS] = sc[m->ix_wC] = sc[m->ix_wR] = ws;
    if (m->ix_Iring >= 0)
        sc[m->ix_Iring] = m->ring_pi.hi;
    if (m->ix_Imot >= 0)
        sc[m->ix_Imot] = P(m, MOTOR_TORQUE_LIMIT);
    if (m->ix_p >= 0)
        sc[m->ix_p] = P(m, SUPPLY_PRESSURE);
    sc[m->ix_T] = 100.0;
    if (m->ix_h >= 0)
        sc[m->ix_h] = dmax(a->h_now, 100.0);
    sc[m->ix_Q] = sc[m->ix_Qcool] = ps;
    m->w->jac_skip[m->ix_Q] = m->w->jac_skip[m->ix_Qcool] = 1;
    if (gear) {
        sc[m->ix_Win] = sc[m->ix_Wload] = ps;
        m->w->jac_skip[m->ix_Win] = m->w->jac_skip[m->ix_Wload] = 1;
    }
    return 0;
}

static void start(cst_model *m, double t0, const double *y)
{
    ros_start(m->w, t0, y);
    m->t0 = t0;
    m->T0 = y[m->ix_T];
    m->ke0 = m->kin == CST_KIN_GEARBOX
                 ? gearbox_kinetic_energy(&m->gear, y[m->ix_wS], y[m->ix_wC], y[m->ix_wR])
                 : 0.0;
    m->peak_T = y[m->ix_T];
    m->peak_t = t0;
    m->peak_at_edge = m->m_ring != RING_LOCKED && model_table_at_edge(m);
    m->rows = NULL;
    m->initialized = 1;
}

int model_initialize(cst_model *m, double t0)
{
    m->initialized = 0;
    m->err[0] = '\0';
    read_settings(m);
    char first[CST_ERR_SIZE];
    if (cst_validate(m, 0, first, (int)sizeof first) > 0)
        return set_error(m, CST_E_PARAM, "%s", first_problem(first));
    model_derive(m);
    int rc = lay_out_state(m);
    if (rc)
        return rc;
    double *y = m->w->ys; /* scratch */
    initial_state(m, t0, y);
    alg a;
    if ((rc = seed_htc(m, t0, y)) || (rc = model_settle_modes(m, t0, y, 0)) ||
        (rc = bumpless_start(m, t0, y)) || (rc = set_error_scales(m, t0, y, &a)))
        return rc;
    start(m, t0, y);
    return 0;
}

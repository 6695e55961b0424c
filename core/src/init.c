/*
 * Initialisation of a model (cst_initialize), in named stages:
 *
 *   read_settings     the enumerations: kinematics, clutch control, motor, load, ...
 *   (validate)        every problem of the setup, the first one reported
 *   model_derive      the components' constants from the parameters
 *   model_lay_out     which states exist and where (from a base: a follower's
 *                     follow its master's, drives.c)
 *   model_allocate    solver, history and breakpoints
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
    /* a rigid belt is the conveyor of load.c, with its constants from the belt data */
    m->has_belt = m->kin == CST_KIN_GEARBOX && m->load == CST_LOAD_BELT;
    if (m->has_belt && !(P(m, BELT_ELEMENTS) >= 1.0))
        m->load = CST_LOAD_CONVEYOR;
    if (m->host) /* a follower turns its master's belt: it has none of its own */
        m->has_belt = 0;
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

/* The cooling options (docs/model.md, Cooling): which are on, the oil (C10-C13),
 * the grooves (C15-C17), the cooler (C33-C35) and the disc node (C40-C42). */
static void derive_cooling(cst_model *m)
{
    m->groove = (int)P(m, HTC_MODEL) == CST_HTC_GROOVE_FLOW;
    const int lim = (int)P(m, EFFECTIVENESS_LIMIT);
    m->limit = lim == CST_LIMIT_ON || (lim == CST_LIMIT_AUTO && m->groove);
    m->three_node = (int)P(m, PACK_MODEL) == CST_PACK_THREE_NODE;
    m->stream = isfinite(P(m, LUBE_FLOW));
    m->sump = isfinite(P(m, SUMP_OIL_MASS));
    m->cooler = (int)P(m, COOLER_COOLANT) != CST_COOLANT_NONE;
    m->pack_oil = P(m, PACK_OIL_VOLUME) > 0.0;
    m->lube_flow = m->stream ? P(m, LUBE_FLOW) : 0.0;
    m->sump_mass = m->sump ? P(m, SUMP_OIL_MASS) : 0.0;
    oil_setup(&m->oil, P(m, OIL_VISCOSITY), P(m, OIL_DENSITY), P(m, OIL_REFERENCE_TEMPERATURE),
              P(m, OIL_VISCOSITY_100), P(m, OIL_EXPANSION), P(m, OIL_HEAT_CAPACITY),
              P(m, OIL_HEAT_CAPACITY_SLOPE), P(m, OIL_CONDUCTIVITY), P(m, OIL_CONDUCTIVITY_SLOPE));
    m->pack_oil_mass = m->pack_oil ? P(m, OIL_DENSITY) * P(m, PACK_OIL_VOLUME) : 0.0;
    /* (C6): the drag follows the oil at T_in only where the oil's properties vary */
    m->drag_varies = isnan(P(m, VISCOUS_DRAG)) && (m->oil.walther || m->oil.beta != 0.0) &&
                     (model_features(m) & CST_NEED_OIL);
    groove_law *g = &m->grv;
    const double w = P(m, GROOVE_WIDTH), dd = P(m, GROOVE_DEPTH);
    g->count = P(m, GROOVE_COUNT);
    g->width = w;
    g->depth = dd;
    g->length = isnan(P(m, GROOVE_LENGTH)) ? P(m, OUTER_RADIUS) - P(m, INNER_RADIUS)
                                           : P(m, GROOVE_LENGTH);
    g->dh = 2.0 * w * dd / (w + dd); /* (C16) */
    g->area = m->disc.area;
    const double a_g = isfinite(g->count) ? g->count * w * g->length : 0.0; /* (C17) */
    g->phi_g = a_g / g->area;
    g->cg = P(m, GROOVE_COEFFICIENT);
    g->cr = P(m, SLIP_COEFFICIENT);
    g->n = P(m, HTC_BLEND_EXPONENT);
    g->has_pref = isfinite(P(m, HTC_PRESSURE_REFERENCE));
    g->p_ref = P(m, HTC_PRESSURE_REFERENCE);
    g->scale = P(m, HTC_SCALE);
    cooler_law *c = &m->cool;
    const int coolant = (int)P(m, COOLER_COOLANT);
    const double cc = isfinite(P(m, COOLER_COOLANT_HEAT_CAPACITY))
                          ? P(m, COOLER_COOLANT_HEAT_CAPACITY)
                          : (coolant == CST_COOLANT_WATER ? 4180.0 : 1007.0);
    c->ua = P(m, COOLER_UA);
    c->c_coolant = P(m, COOLER_COOLANT_FLOW) * cc;
    c->crossflow = (int)P(m, COOLER_ARRANGEMENT) == CST_COOLER_CROSSFLOW;
    const double t_air = isnan(P(m, SUMP_AIR_TEMPERATURE)) ? P(m, AMBIENT_TEMPERATURE)
                                                           : P(m, SUMP_AIR_TEMPERATURE);
    c->T_in = isnan(P(m, COOLER_COOLANT_TEMPERATURE)) ? t_air : P(m, COOLER_COOLANT_TEMPERATURE);
    disc_node *dn = &m->dnode;
    const double n_fd = isnan(P(m, FRICTION_DISCS)) ? P(m, SEPARATOR_DISCS) + 1.0
                                                    : P(m, FRICTION_DISCS);
    const double area = m->disc.area, dl = P(m, LINING_THICKNESS), kl = P(m, LINING_CONDUCTIVITY);
    dn->heat_capacity = n_fd * area * /* (C40) */
                        (P(m, DISC_CORE_DENSITY) * P(m, DISC_CORE_THICKNESS) *
                             P(m, DISC_CORE_HEAT_CAPACITY) +
                         2.0 * P(m, LINING_DENSITY) * dl * P(m, LINING_HEAT_CAPACITY));
    dn->area_g = m->stream && m->groove ? a_g : 0.0;
    dn->g_land = kl * (area - a_g) / dl;                                 /* (C41) */
    dn->r_bottom = (dl - (a_g > 0.0 ? dd : 0.0)) / kl;                   /* (C42) */
    dn->faces = P(m, FRICTION_SURFACES);
}

/* disc heat balance and HTC, Eqs. 4.9-4.14 */
static void derive_thermal(cst_model *m)
{
    m->use_table = isnan(P(m, HTC)) && (int)P(m, HTC_MODEL) == CST_HTC_THESIS;
    m->has_lag = P(m, HTC_RISE_TIME) > 0.0;
    m->delay = P(m, HTC_DELAY);
    if (isnan(m->delay)) /* "from-flow", (C7): tau_d = V_feed / Q */
        m->delay = P(m, FEED_VOLUME) / P(m, LUBE_FLOW);
    m->has_delay = m->delay > 0.0;
    disc_thermal *d = &m->disc;
    d->area = clutch_friction_area(P(m, OUTER_RADIUS), P(m, INNER_RADIUS));
    d->heat_capacity = thermal_heat_capacity(P(m, SEPARATOR_DENSITY), d->area,
                                             P(m, SEPARATOR_THICKNESS),
                                             P(m, SEPARATOR_HEAT_CAPACITY));
    d->discs = P(m, SEPARATOR_DISCS);
    /* (C1): N_f / N_sep by default, 1.0 exactly for the thesis's clutch */
    d->faces = isnan(P(m, COOLED_FACES)) ? P(m, FRICTION_SURFACES) / P(m, SEPARATOR_DISCS)
                                         : P(m, COOLED_FACES);
    /* (C3), (C4) */
    d->phi = isnan(P(m, SEPARATOR_HEAT_FRACTION))
                 ? thermal_effusivity_split(P(m, SEPARATOR_CONDUCTIVITY), P(m, SEPARATOR_DENSITY),
                                            P(m, SEPARATOR_HEAT_CAPACITY), P(m, LINING_CONDUCTIVITY),
                                            P(m, LINING_DENSITY), P(m, LINING_HEAT_CAPACITY))
                 : P(m, SEPARATOR_HEAT_FRACTION);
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
    else if (m->host) /* a follower's share controller (D5), on the pressure */
        m->ring_pi = (pi_gains){P(m, DRIVE_SHARE_GAIN),
                                P(m, DRIVE_SHARE_GAIN) / P(m, DRIVE_SHARE_RESET_TIME), 0.0,
                                P(m, SUPPLY_PRESSURE)};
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
    gearbox_setup(&m->gear, J, r_S, r_R, P(m, MESH_LOSS));
    m->w_motor = P(m, MOTOR_SPEED);
    m->w_ring_free = gearbox_free_ring_speed(m->alpha, m->n12, m->w_motor);
}

/* the induction motor's curve from its datasheet (motor.c; validation has
 * checked that there is one) */
static void derive_motor(cst_model *m)
{
    if (m->kin != CST_KIN_GEARBOX || m->motor != CST_MOTOR_INDUCTION)
        return;
    const induction_data d = induction_data_from(m->p, &m->curve);
    char why[CST_ERR_SIZE];
    induction_setup(&m->im, &d, why, (int)sizeof why);
}

/* the belt from its data (belt.c): a rigid belt becomes the conveyor at the
 * carrier; an elastic one puts its head node and the drive pulley on it */
static void derive_belt(cst_model *m)
{
    if (m->host && m->kin == CST_KIN_GEARBOX) {
        /* a follower's carrier turns its pulley: the tail node with the tail
         * pulley's inertia, or a carry node with a drive pulley's */
        const belt_line *b = &m->host->belt;
        const double node = (int)P(m, DRIVE_POSITION) == CST_DRIVE_TAIL
                                ? b->m_tail * b->r * b->r
                                : b->m_carry * b->l * b->r * b->r + b->J_drive;
        /* the belt replaces the rigid load (load.inertia), as it does the master's */
        const double J[3] = {m->gear.J[0], P(m, CARRIER_INERTIA) + node, m->gear.J[2]};
        gearbox_setup(&m->gear, J, -m->gear.K[0], -m->gear.K[2], m->gear.loss);
        return;
    }
    if (!m->has_belt)
        return;
    belt_line *b = &m->belt;
    belt_setup(b, m->p, gearbox_carrier_speed_ring_held(m->alpha,
                                                        gearbox_sun_speed(m->n12, m->w_motor)));
    double J_load;
    if (b->n == 0) {
        conveyor *c = &m->conv;
        belt_rigid_load(b, &J_load, &c->coulomb, &c->viscous, &c->gravity, &c->breakaway);
    } else {
        J_load = (b->m_head * b->r * b->r + b->J_drive) / b->drives;
    }
    const double J[3] = {m->gear.J[0], P(m, CARRIER_INERTIA) + J_load, m->gear.J[2]};
    gearbox_setup(&m->gear, J, -m->gear.K[0], -m->gear.K[2], m->gear.loss);
}

void model_derive(cst_model *m)
{
    const int features = model_features(m);
    derive_clutch(m, features);
    derive_thermal(m);
    derive_cooling(m);
    derive_control(m);
    derive_gearbox(m);
    derive_motor(m);
    derive_belt(m);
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
    if (m->motor == CST_MOTOR_INDUCTION) {
        out[CST_D_MOTOR_RATED_TORQUE] = m->im.T_rated;
        out[CST_D_MOTOR_RATED_SLIP] = m->im.s_n;
        out[CST_D_MOTOR_BREAKDOWN_SLIP] = m->im.s_b;
        out[CST_D_MOTOR_CURVE_SHAPE] = m->im.eps;
        out[CST_D_MOTOR_BREAKDOWN_TORQUE] = m->im.T_b;
        out[CST_D_MOTOR_LOCKED_ROTOR_TORQUE] = induction_torque(&m->im, 0.0);
    }
    replay_torque_ratios(m, &out[CST_D_CLUTCH_TORQUE_RATIO], &out[CST_D_LOAD_TORQUE_RATIO]);
    if (m->has_belt || m->host) /* a follower: its pulley's */
        belt_derived(m, out);
    return 0;
}

/* ---- state layout ---------------------------------------------------------------- */

/* The pack's and the oil path's temperatures, those of their options that are on. */
static void lay_out_cooling_nodes(cst_model *m, int *n)
{
    if (m->three_node)
        m->ix_Td = (*n)++;
    if (m->pack_oil)
        m->ix_Tpo = (*n)++;
    if (m->sump)
        m->ix_Ts = (*n)++;
}

/* Which states the configuration has, in the order of model.c's header (the
 * quadratures last, as the solver needs them); then the solver's workspace,
 * the delay's history and the breakpoints, all allocated here and nowhere
 * during a run. */
int model_lay_out(cst_model *m, int base)
{
    const int gear = m->kin == CST_KIN_GEARBOX;
    int n = base;
    m->base = base;
    m->ix_wS = m->ix_wC = m->ix_wR = m->ix_Iring = m->ix_Imot = m->ix_p = m->ix_h = -1;
    m->ix_Win = m->ix_Wload = m->ix_Qmesh = -1;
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
    const int elastic = m->load == CST_LOAD_BELT && !m->host;
    m->ix_belt = m->ix_Wres = m->ix_Wdamp = m->ix_Wfric = m->ix_x = -1;
    /* the cooling options' states, present only when their option is on, so that a
     * thesis run's state vector (and so every step) is unchanged; before an elastic
     * belt, in the border of its banded Jacobian with the drive's states that they
     * couple to (the band's rows reach the border through the head node alone) */
    m->ix_Td = m->ix_Tpo = m->ix_Ts = m->ix_Qres = m->ix_Qcooler = m->ix_Qcase = -1;
    if (elastic)
        lay_out_cooling_nodes(m, &n);
    if (elastic) {
        m->ix_belt = n;
        n += belt_state_count(&m->belt);
    } else {
        lay_out_cooling_nodes(m, &n);
    }
    m->ix_Q = n++;
    m->ix_Qcool = n++;
    if (gear) {
        m->ix_Win = n++;
        m->ix_Wload = n++;
        if (m->gear.loss > 0.0)
            m->ix_Qmesh = n++;
    }
    if (elastic) {
        m->ix_Wres = n++;
        m->ix_Wdamp = n++;
        if (m->belt.gravity) {
            m->ix_Wfric = n++;
            m->ix_x = n++;
        }
    }
    if (m->pack_oil && !m->sump)
        m->ix_Qres = n++;
    if (m->sump) {
        m->ix_Qcooler = n++;
        m->ix_Qcase = n++;
    }
    m->n_end = n;
    m->n = n;
    return n;
}

/* The solver's workspace for n states in all (this model's and its followers')
 * and n_events event functions, which a follower borrows from its master; the
 * delay's history and the breakpoints; all allocated here and nowhere during
 * a run. */
int model_allocate(cst_model *m, int n, int n_events)
{
    const int elastic = m->ix_belt >= 0;
    m->n = n;
    if (!m->host)
        ros_destroy(m->w);
    m->w = NULL;
    free(m->scratch);
    free(m->belt_T);
    m->belt_T = NULL;
    free(m->dense_y);
    if (m->host) {
        m->w = m->host->w;
    } else if (elastic && m->n_drives == 0) {
        /* the elastic belt is a band (cst_belt.h), bordered by the drive's states
         * before it; with a tail drive the tail couples too, and the matrix is dense */
        m->w = ros_create_banded(n, n_events, m->ix_belt, BELT_COUPLING, BELT_BAND_LOWER,
                                 BELT_BAND_UPPER);
        if (m->w) /* only the carrier's speed reaches the belt */
            for (int j = 0; j < m->ix_belt; j++)
                m->w->reach[j] = j == m->ix_wC;
    } else {
        m->w = ros_create(n, n_events);
    }
    m->scratch = calloc((size_t)n, sizeof(double));
    m->dense_y = calloc((size_t)n, sizeof(double));
    if (elastic)
        m->belt_T = calloc((size_t)(2 * m->belt.n + belt_state_count(&m->belt)), sizeof(double));
    if (!m->oil_cache)
        m->oil_cache = malloc(3 * sizeof *m->oil_cache);
    if (m->oil_cache)
        for (int k = 0; k < 3; k++)
            m->oil_cache[k].T = NAN;
    if (!m->groove_cache)
        m->groove_cache = malloc(sizeof *m->groove_cache);
    if (m->groove_cache)
        m->groove_cache->T_in = NAN;
    if (!m->w || !m->scratch || !m->dense_y || !m->oil_cache || !m->groove_cache ||
        (elastic && !m->belt_T))
        return set_error(m, CST_E_MEMORY, "out of memory");
    if (!m->host) {
        m->w->err = m->err;
        m->w->err_size = (int)sizeof m->err;
        m->w->rtol = m->rtol;
        m->w->fixed_step = m->fixed_step;
        m->w->max_step = m->max_step;
        m->w->max_steps = m->step_budget;
    }
    if (m->has_delay && !(m->w->max_step > 0.0 && m->w->max_step <= m->delay)) {
        /* the method of steps: no step longer than the delay (a follower's
         * delay caps its master's solver) */
        m->w->max_step = m->delay;
        m->w->max_step_is = "HTC delay (thermal.htc_delay), which caps the step,";
    }
    if (m->has_delay && !m->hist.t) {
        m->hist.cap = CST_HISTORY_CAP;
        m->hist.t = malloc(CST_HISTORY_CAP * sizeof(double));
        m->hist.v = malloc(CST_HISTORY_CAP * sizeof(double));
        m->hist.hunt = calloc(1, sizeof(int));
        if (!m->hist.t || !m->hist.v || !m->hist.hunt)
            return set_error(m, CST_E_MEMORY, "out of memory");
    }
    if (m->has_delay && m->groove && !m->hist_f.t) {
        m->hist_f.cap = CST_HISTORY_CAP;
        m->hist_f.t = malloc(CST_HISTORY_CAP * sizeof(double));
        m->hist_f.v = malloc(CST_HISTORY_CAP * sizeof(double));
        m->hist_f.hunt = calloc(1, sizeof(int));
        if (!m->hist_f.t || !m->hist_f.v || !m->hist_f.hunt)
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
    memset(y + m->base, 0, (size_t)(m->n_end - m->base) * sizeof(double));
    m->anchor = t0;
    const int gear = m->kin == CST_KIN_GEARBOX;
    if (gear) {
        /* an induction motor's direct-on-line start begins at rest */
        const int at_rest = m->motor == CST_MOTOR_INDUCTION && isfinite(m->im.start);
        const double wS = gearbox_sun_speed(m->n12, at_rest ? 0.0 : m->w_motor);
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
    if (m->ix_belt >= 0) /* at rest, or all of it at the carrier's speed */
        belt_rest_state(&m->belt, -m->belt.r * y[m->ix_wC], y + m->ix_belt);
    /* the friction discs start with the separators, the oil nodes with the sump */
    const double Ts0 = isnan(P(m, SUMP_INITIAL_TEMPERATURE)) ? Tamb0 : P(m, SUMP_INITIAL_TEMPERATURE);
    m->Td0 = y[m->ix_T];
    m->Ts0 = Ts0;
    m->Tpo0 = m->sump ? Ts0 : Tamb0;
    if (m->ix_Td >= 0)
        y[m->ix_Td] = m->Td0;
    if (m->ix_Tpo >= 0)
        y[m->ix_Tpo] = m->Tpo0;
    if (m->ix_Ts >= 0)
        y[m->ix_Ts] = m->Ts0;
    if (m->has_carry) { /* a duty's next start: the temperatures carried over */
        const int ix[] = {m->ix_T, m->ix_Td, m->ix_Tpo, m->ix_Ts};
        const double *c[] = {&m->carry[0], &m->carry[2], &m->carry[3], &m->carry[4]};
        for (int k = 0; k < 4; k++)
            if (ix[k] >= 0 && isfinite(*c[k]))
                y[ix[k]] = *c[k];
        m->Td0 = m->ix_Td >= 0 ? y[m->ix_Td] : m->Td0;
        m->Tpo0 = m->ix_Tpo >= 0 ? y[m->ix_Tpo] : m->Tpo0;
        m->Ts0 = m->ix_Ts >= 0 ? y[m->ix_Ts] : m->Ts0;
    }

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
    history_reset(&m->hist_f, 0.0); /* empty unless groove flow is delayed */
    if (delayed && m->groove) { /* the drivers of the groove-flow HTC (C8) */
        history_reset(&m->hist, m->delay / 4096.0);
        history_reset(&m->hist_f, m->delay / 4096.0);
        history_append(&m->hist, t0, a.n_lk, t0 - 1.0, 1);
        history_append(&m->hist_f, t0, a.F_lk, t0 - 1.0, 1);
    } else if (delayed) {
        history_reset(&m->hist, m->delay / 4096.0);
        history_append(&m->hist, t0, a.h_now, t0 - 1.0, 1);
    }
    if (m->ix_h >= 0)
        y[m->ix_h] = m->has_carry && isfinite(m->carry[1]) ? m->carry[1] : a.h_now;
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

/* The speeds with the motor at w [rad/s] and the carrier where it is (Eqs. 3.1, 3.2). */
static void set_motor_speed(const cst_model *m, double w, double *y)
{
    y[m->ix_wS] = gearbox_sun_speed(m->n12, w);
    y[m->ix_wR] = gearbox_ring_speed(m->alpha, y[m->ix_wS], y[m->ix_wC]);
}

/* An induction motor on the line from t0 runs where its curve gives the torque
 * that the drive takes with the sun held at that speed; that torque depends
 * on the speed (the ring's drag), so a few passes find the point. */
static int induction_running_start(cst_model *m, double t0, double *y)
{
    if (m->kin != CST_KIN_GEARBOX || m->motor != CST_MOTOR_INDUCTION || isfinite(m->im.start))
        return 0;
    double w = m->w_motor;
    for (int pass = 0; pass < 20; pass++) {
        set_motor_speed(m, w, y);
        alg a;
        m->motor = CST_MOTOR_SPEED_SOURCE;
        const int rc = model_eval(m, t0, y, &a);
        m->motor = CST_MOTOR_INDUCTION;
        if (rc)
            return rc;
        const double T = gearbox_input_torque(m->n12, a.tau[0]);
        const double w_next = induction_speed_for_torque(&m->im, T);
        if (isnan(w_next))
            return set_error(m, CST_E_PARAM,
                             "%s: the induction motor cannot carry the drive's torque at the "
                             "start (%.6g N m, breakdown torque %.6g N m)",
                             m->im.curve ? "motor.curve" : "motor.breakdown_torque_ratio", T,
                             m->im.T_b);
        const int done = fabs(w_next - w) <= 1e-13 * m->im.w_sync;
        w = w_next;
        if (done)
            break;
    }
    set_motor_speed(m, w, y);
    int rc;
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
        if (m->motor == CST_MOTOR_INDUCTION)
            ps = dmax(ps, m->im.T_b * m->im.w_sync);
    }
    double *sc = m->w->scale;
    for (int i = m->base; i < m->n_end; i++)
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
    if (m->ix_belt >= 0)
        belt_error_scales(m, ws, ps, sc, m->w->jac_skip);
    /* the cooling's temperatures as the disc's, its heats as the clutch's */
    const int temps[] = {m->ix_Td, m->ix_Tpo, m->ix_Ts};
    for (int k = 0; k < 3; k++)
        if (temps[k] >= 0)
            sc[temps[k]] = 100.0;
    const int heats[] = {m->ix_Qres, m->ix_Qcooler, m->ix_Qcase, m->ix_Qmesh};
    for (int k = 0; k < 4; k++)
        if (heats[k] >= 0) {
            sc[heats[k]] = ps;
            m->w->jac_skip[heats[k]] = 1;
        }
    return 0;
}

static void start(cst_model *m, double t0, const double *y)
{
    if (!m->host)
        ros_start(m->w, t0, y);
    m->t0 = t0;
    m->T0 = y[m->ix_T];
    m->ke0 = m->kin == CST_KIN_GEARBOX
                 ? gearbox_kinetic_energy(&m->gear, y[m->ix_wS], y[m->ix_wC], y[m->ix_wR])
                 : 0.0;
    m->peak_T = y[m->ix_T];
    m->peak_t = t0;
    m->peak_out = m->peak_sump = -INFINITY;
    model_start_damage(m, t0, y);
    m->peak_at_edge = m->m_ring != RING_LOCKED && model_table_at_edge(m);
    m->rows = NULL;
    model_belt_start(m, y);
    m->initialized = 1;
}

/* cst_initialize's first stages: the settings, every problem of the setup
 * (the first one reported) and the derived constants. */
int model_prepare(cst_model *m)
{
    m->initialized = 0;
    m->err[0] = '\0';
    read_settings(m);
    char first[CST_ERR_SIZE];
    if (cst_validate(m, 0, first, (int)sizeof first) > 0)
        return set_error(m, CST_E_PARAM, "%s", first_problem(first));
    model_derive(m);
    return 0;
}

/* The state at t0 in y (the whole vector's; this model's entries), with the
 * modes, history and integrators that go with it; *a the model there. */
int model_start_state(cst_model *m, double t0, double *y, alg *a)
{
    int rc;
    if ((rc = seed_htc(m, t0, y)) || (rc = model_settle_modes(m, t0, y, 0)) ||
        (rc = bumpless_start(m, t0, y)) || (rc = induction_running_start(m, t0, y)) ||
        (rc = set_error_scales(m, t0, y, a)))
        return rc;
    return 0;
}

void model_initial_state(cst_model *m, double t0, double *y)
{
    initial_state(m, t0, y);
}

void model_start(cst_model *m, double t0, const double *y, const alg *a)
{
    start(m, t0, y);
    m->peak_current = a->I_m;
}

int model_initialize(cst_model *m, double t0)
{
    if (m->n_drives > 0 || m->host)
        return drives_initialize(m, t0);
    int rc = model_prepare(m);
    if (rc)
        return rc;
    model_lay_out(m, 0);
    if ((rc = model_allocate(m, m->n_end, N_EV)))
        return rc;
    double *y = m->w->ys; /* scratch */
    initial_state(m, t0, y);
    alg a;
    if ((rc = model_start_state(m, t0, y, &a)))
        return rc;
    model_start(m, t0, y, &a);
    return 0;
}

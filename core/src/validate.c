/*
 * Parameter validation: which features the settings use (and so which
 * parameters they need), each value's own rule (cstsim_params.def's check
 * column), and the rules between parameters and inputs.  Every problem is
 * reported, not only the first (report.c collects them).
 */
#include "internal.h"

#include <string.h>

/* The cooling options' needs (docs/model.md, Cooling, section 7). */
static int cooling_features(const cst_model *m)
{
    int f = 0;
    const int groove = (int)P(m, HTC_MODEL) == CST_HTC_GROOVE_FLOW;
    const int lim = (int)P(m, EFFECTIVENESS_LIMIT);
    if (groove)
        f |= CST_NEED_GROOVE | CST_NEED_STREAM;
    if (lim == CST_LIMIT_ON || isfinite(P(m, SUMP_OIL_MASS)) || P(m, PACK_OIL_VOLUME) > 0.0)
        f |= CST_NEED_STREAM;
    if ((int)P(m, PACK_MODEL) == CST_PACK_THREE_NODE)
        f |= CST_NEED_THREE_NODE;
    if ((int)P(m, COOLER_COOLANT) != CST_COOLANT_NONE)
        f |= CST_NEED_COOLER;
    if (isnan(P(m, HTC_DELAY)))
        f |= CST_NEED_FEED | CST_NEED_STREAM;
    return f;
}

int model_features(const cst_model *m)
{
    const int kin = (int)P(m, KINEMATICS), ctrl = (int)P(m, CLUTCH_CONTROL);
    int f = CST_NEED_THERMAL | CST_NEED_CLUTCH;
    const int pressure = ctrl == CST_CTRL_PRESSURE_PI || ctrl == CST_CTRL_PRESSURE_COMMAND;
    const int force_based = pressure || ctrl == CST_CTRL_PRESCRIBED_FORCE;
    if (kin == CST_KIN_GEARBOX) {
        f |= CST_NEED_GEAR;
        if ((int)P(m, MOTOR_MODEL) == CST_MOTOR_PI)
            f |= CST_NEED_MOTOR_PI;
        if ((int)P(m, MOTOR_MODEL) == CST_MOTOR_INDUCTION)
            f |= CST_NEED_INDUCTION |
                 ((int)P(m, MOTOR_CURVE) == CST_MOTOR_CURVE_KLOSS ? CST_NEED_KLOSS : 0);
        if ((int)P(m, LOAD_MODEL) == CST_LOAD_CONVEYOR)
            f |= CST_NEED_CONVEYOR;
        if ((int)P(m, LOAD_MODEL) == CST_LOAD_BELT)
            f |= CST_NEED_BELT;
    }
    if (pressure)
        f |= CST_NEED_PRESSURE;
    if (force_based) {
        f |= CST_NEED_FRICTION;
        if ((int)P(m, LOCKUP_MODEL) == CST_LOCKUP_SWITCH)
            f |= CST_NEED_TANH;
    } else if (m->sig[CST_SIG_APPLIED_FORCE].n == 0 &&
               ((isnan(P(m, HTC)) && (int)P(m, HTC_MODEL) == CST_HTC_THESIS) ||
                ((int)P(m, HTC_MODEL) == CST_HTC_GROOVE_FLOW &&
                 isfinite(P(m, HTC_PRESSURE_REFERENCE))))) {
        f |= CST_NEED_FRICTION; /* the force behind the torque, for the HTC table */
    }
    f |= cooling_features(m);
    if (ctrl == CST_CTRL_PRESSURE_PI)
        f |= CST_NEED_PRESSURE_PI;
    if (ctrl == CST_CTRL_TORQUE_PI)
        f |= CST_NEED_TORQUE_PI;
    if ((ctrl == CST_CTRL_PRESSURE_PI || ctrl == CST_CTRL_TORQUE_PI) &&
        m->sig[CST_SIG_RING_SPEED_REFERENCE].n == 0)
        f |= CST_NEED_RING_PI;
    if (isnan(P(m, VISCOUS_DRAG)) && force_based)
        f |= CST_NEED_OIL;
    return f;
}

/* ---- one value ------------------------------------------------------------ */

static void check_value(problems *pr, int i, double v)
{
    const char *key = cst_param_name(i);
    const int c = cst_param_check(i);
    const double size = fabs(v);
    if (size > CST_PLAUSIBLE_MAX || (size > 0.0 && size < CST_PLAUSIBLE_MIN))
        problem(pr, key, "is beyond physical plausibility (got %g; magnitudes from %g to %g in SI "
                "units, or 0)", v, CST_PLAUSIBLE_MIN, CST_PLAUSIBLE_MAX);
    else if (c == CST_CHECK_POSITIVE && !(v > 0.0))
        problem(pr, key, "must be > 0 (got %g)", v);
    else if (c == CST_CHECK_NONNEGATIVE && !(v >= 0.0))
        problem(pr, key, "must be >= 0 (got %g)", v);
    else if (c == CST_CHECK_COUNT && !(v >= 1.0 && v == floor(v)))
        problem(pr, key, "must be a whole number >= 1 (got %g)", v);
    else if (c >= CST_CHECK_ENUM(0) && !(v >= 0.0 && v < c - 100 && v == floor(v)))
        problem(pr, key, "must be one of 0..%d (got %g)", c - 101, v);
}

int cst_check_value(int id, double value, char *buf, int size)
{
    problems pr = problems_start(buf, size);
    if (id < 0 || id >= CST_NUM_PARAMS) {
        problem(&pr, "?", "unknown parameter id %d", id);
        return pr.count;
    }
    if (isinf(value))
        problem(&pr, cst_param_name(id), "must be finite (got %g)", value);
    else if (!isnan(value))
        check_value(&pr, id, value);
    return pr.count;
}

/* ---- the whole setup -------------------------------------------------------- */

/* Each parameter's own rule, and whether the features in use have it. */
static void check_each_value(const cst_model *m, int flags, problems *pr)
{
    const int features = model_features(m);
    for (int i = 0; i < CST_NUM_PARAMS; i++) {
        const double v = m->p[i];
        const int needed = (cst_param_needed_by(i) & features) != 0;
        if (isnan(v)) {
            if (needed && !(flags & CST_VALIDATE_VALUES_ONLY))
                problem(pr, cst_param_name(i), "is needed here but not given");
            continue;
        }
        if (isinf(v)) {
            problem(pr, cst_param_name(i), "must be finite (got %g)", v);
            continue;
        }
        if (cst_param_check(i) < CST_CHECK_ENUM(0))
            check_value(pr, i, v);
    }
}

/* The cooling options' rules (docs/model.md, Cooling, section 7). */
static void check_cooling(const cst_model *m, problems *pr)
{
    const double n_c = P(m, COOLED_FACES), phi = P(m, SEPARATOR_HEAT_FRACTION);
    const double n_f = P(m, FRICTION_SURFACES), n_sep = P(m, SEPARATOR_DISCS);
    const double faces = isnan(n_c) ? n_f / n_sep : n_c;
    if (isfinite(n_c) && !(n_c > 0.0 && n_c <= 2.0))
        problem(pr, "thermal.cooled_faces", "must lie in (0, 2] (got %g)", n_c);
    if (isnan(n_c) && isfinite(faces) && !(faces <= 2.0))
        problem(pr, "thermal.cooled_faces",
                "defaults to clutch.friction_surfaces / clutch.separator_discs = %g, more than "
                "the 2 faces a separator has; give it",
                faces);
    if (isfinite(phi) && !(phi <= 1.0))
        problem(pr, "thermal.separator_heat_fraction", "must lie in [0, 1] (got %g)", phi);
    if (P(m, MESH_LOSS) > 0.5)
        problem(pr, "gearbox.mesh_loss",
                "must be at most 0.5: it is the meshes' and bearings' loss as a fraction of "
                "the power they transmit, a few per cent in a planetary stage (got %g)",
                P(m, MESH_LOSS));
    if (P(m, HTC_BLEND_EXPONENT) < 2.0)
        problem(pr, "thermal.htc_blend_exponent",
                "must be >= 2, so that the HTC is C1 at zero slip (got %g)",
                P(m, HTC_BLEND_EXPONENT));
    if ((int)P(m, COOLER_COOLANT) != CST_COOLANT_NONE && isnan(P(m, SUMP_OIL_MASS)))
        problem(pr, "cooler.coolant", "a cooler needs a sump (sump.oil_mass)");
    if ((int)P(m, PACK_MODEL) == CST_PACK_THREE_NODE) {
        if (isfinite(faces) && fabs(faces - n_f / n_sep) > 1e-12)
            problem(pr, "thermal.cooled_faces",
                    "must be clutch.friction_surfaces / clutch.separator_discs (%g) with the "
                    "three-node pack",
                    n_f / n_sep);
        if ((int)P(m, HTC_MODEL) == CST_HTC_GROOVE_FLOW &&
            !(P(m, LINING_THICKNESS) > P(m, GROOVE_DEPTH)))
            problem(pr, "thermal.lining_thickness",
                    "must exceed clutch.groove_depth with the three-node pack (%g m <= %g m)",
                    P(m, LINING_THICKNESS), P(m, GROOVE_DEPTH));
    }
}

/* An induction motor's datasheet gives a curve, and a curve given as points fits
 * its rated point (motor.c says why not). */
static void check_induction(const cst_model *m, problems *pr)
{
    const int f = model_features(m);
    if (!(f & CST_NEED_INDUCTION))
        return;
    const induction_data d = induction_data_from(m->p, &m->curve);
    if (isnan(d.w_sync) || isnan(d.w_rated))
        return; /* reported as missing */
    if ((f & CST_NEED_KLOSS) ? isnan(d.P_rated) || isnan(d.breakdown_ratio) : !d.curve)
        return; /* reported as missing (check_configuration: the curve) */
    induction_motor im;
    char why[CST_ERR_SIZE];
    if (induction_setup(&im, &d, why, (int)sizeof why)) {
        char *tab = strchr(why, '\t');
        if (tab)
            *tab++ = '\0';
        problem(pr, why, "%s", tab ? tab : "");
    }
}

/* Rules between parameters, and physical plausibility. */
static void check_relations(const cst_model *m, problems *pr)
{
    if (P(m, INNER_RADIUS) >= P(m, OUTER_RADIUS))
        problem(pr, "clutch.inner_radius", "must be smaller than clutch.outer_radius (%g m >= %g m)",
                P(m, INNER_RADIUS), P(m, OUTER_RADIUS));
    if (P(m, RING_TEETH) <= P(m, SUN_TEETH))
        problem(pr, "gearbox.ring_teeth", "must be larger than gearbox.sun_teeth (%g <= %g)",
                P(m, RING_TEETH), P(m, SUN_TEETH));
    if (P(m, AMBIENT_TEMPERATURE) < -273.15)
        problem(pr, "thermal.ambient_temperature", "is below absolute zero (%g degC)",
                P(m, AMBIENT_TEMPERATURE));
    if (P(m, INITIAL_TEMPERATURE) < -273.15)
        problem(pr, "thermal.initial_temperature", "is below absolute zero (%g degC)",
                P(m, INITIAL_TEMPERATURE));
    const double mu = P(m, FRICTION_SLOPE) * P(m, AMBIENT_TEMPERATURE) + P(m, FRICTION_OFFSET);
    if (isfinite(mu) && !(mu > 0.0 && mu <= 1.0))
        problem(pr, "clutch.friction_offset",
                "gives a friction coefficient of %g at the ambient temperature "
                "(C1 T_amb + C2 must lie in (0, 1]; wet clutches run at 0.05-0.15)",
                mu);
    if (P(m, LOAD_BREAKAWAY_TORQUE) < P(m, LOAD_COULOMB_TORQUE))
        problem(pr, "load.breakaway_torque",
                "must be at least load.coulomb_torque (static resistance %g N*m < running "
                "resistance %g N*m: the belt would stop and start endlessly)",
                P(m, LOAD_BREAKAWAY_TORQUE), P(m, LOAD_COULOMB_TORQUE));
    if ((P(m, HTC_RISE_TIME) > 0.0) != (P(m, HTC_FALL_TIME) > 0.0))
        problem(pr, "thermal.htc_rise_time",
                "and thermal.htc_fall_time must both be > 0 (a lag) or both 0 (no lag)");
    if (P(m, PRETENSION_SPEED) >= 1.0)
        problem(pr, "controller.pretension_speed",
                "must be below 1, a fraction of the belt's full speed (got %g)",
                P(m, PRETENSION_SPEED));
    check_cooling(m, pr);
    belt_check(m, pr);
    drives_check(m, pr);
    check_induction(m, pr);
}

/* Whether the configuration has the tables and inputs it needs. */
static void check_configuration(const cst_model *m, problems *pr)
{
    if (isnan(P(m, HTC)) && m->htc.nf == 0 && (int)P(m, HTC_MODEL) == CST_HTC_THESIS)
        problem(pr, "thermal.htc", "is neither a number nor a table");
    if ((model_features(m) & CST_NEED_INDUCTION) &&
        (int)P(m, MOTOR_CURVE) == CST_MOTOR_CURVE_TABLE && m->curve.n == 0)
        problem(pr, "motor.curve", "is a table, but no curve is given (cst_set_motor_curve)");
    const int kin = (int)P(m, KINEMATICS), ctrl = (int)P(m, CLUTCH_CONTROL);
    if (kin == CST_KIN_PRESCRIBED_SLIP && (ctrl == CST_CTRL_TORQUE_PI || ctrl == CST_CTRL_PRESSURE_PI))
        problem(pr, "scenario.clutch_control", "a ring-speed controller needs gearbox kinematics");
    if (kin == CST_KIN_GEARBOX && (int)P(m, MOTOR_MODEL) == CST_MOTOR_TORQUE &&
        m->sig[CST_SIG_MOTOR_TORQUE].n == 0)
        problem(pr, cst_signal_name(CST_SIG_MOTOR_TORQUE),
                "input signal is needed here (motor.model = torque) but not given");
    static const struct {
        int when_kin, when_ctrl, sig;
    } needs[] = {
        {CST_KIN_PRESCRIBED_SLIP, -1, CST_SIG_SLIP_SPEED},
        {-1, CST_CTRL_PRESCRIBED_TORQUE, CST_SIG_CLUTCH_TORQUE},
        {-1, CST_CTRL_PRESCRIBED_FORCE, CST_SIG_APPLIED_FORCE},
        {-1, CST_CTRL_PRESSURE_COMMAND, CST_SIG_PRESSURE_COMMAND},
    };
    for (size_t i = 0; i < sizeof needs / sizeof needs[0]; i++)
        if ((needs[i].when_kin == kin || needs[i].when_ctrl == ctrl) && m->sig[needs[i].sig].n == 0)
            problem(pr, cst_signal_name(needs[i].sig), "input signal is needed here but not given");
    if (kin == CST_KIN_GEARBOX && (int)P(m, MOTOR_MODEL) == CST_MOTOR_SPEED_SOURCE &&
        (int)P(m, LOAD_MODEL) == CST_LOAD_CONVEYOR && ctrl == CST_CTRL_TORQUE_PI)
        problem(pr, "load.model", "a conveyor with a torque-PI clutch needs motor.model = PI");
}

int cst_validate(const cst_model *m, int flags, char *buf, int size)
{
    problems pr = problems_start(buf, size);
    /* the enumerations decide which features are used: check them first */
    for (int i = 0; i < CST_NUM_PARAMS; i++)
        if (cst_param_check(i) >= CST_CHECK_ENUM(0))
            check_value(&pr, i, m->p[i]);
    if (pr.count > 0)
        return pr.count;
    check_each_value(m, flags, &pr);
    check_relations(m, &pr);
    if (!(flags & CST_VALIDATE_VALUES_ONLY))
        check_configuration(m, &pr);
    return pr.count;
}

/* ---- parameters a configuration uses ------------------------------------------ */

int cst_param_used(const cst_model *m, int id)
{
    if (id < 0 || id >= CST_NUM_PARAMS)
        return 0;
    if (id >= CST_P_BELT_ELEMENTS && id <= CST_P_BELT_STRIBECK_SPEED)
        return belt_param_used(m, id);
    const int f = model_features(m);
    const int need = cst_param_needed_by(id);
    if (need)
        return (need & f) != 0;
    const int gear = (f & CST_NEED_GEAR) != 0;
    const int ctrl = (int)P(m, CLUTCH_CONTROL);
    const int table = isnan(P(m, HTC));
    switch (id) {
    case CST_P_DRIVE_POSITION: /* the elastic belt's drives (drives.c) */
        return gear && (int)P(m, LOAD_MODEL) == CST_LOAD_BELT && P(m, BELT_ELEMENTS) >= 1.0;
    case CST_P_DRIVE_SHARE:
    case CST_P_DRIVE_SHARE_GAIN:
    case CST_P_DRIVE_SHARE_RESET_TIME:
    case CST_P_DRIVE_SPEED_LIMIT:
        return gear && (int)P(m, DRIVE_POSITION) != CST_DRIVE_HEAD;
    case CST_P_DRIVE_DISTANCE:
        return gear && (int)P(m, DRIVE_POSITION) == CST_DRIVE_CARRY;
    case CST_P_INITIAL_CARRIER_SPEED:
    case CST_P_MOTOR_INERTIA:
    case CST_P_LOAD_INERTIA:
    case CST_P_MOTOR_MODEL:
    case CST_P_LOAD_MODEL:
        return gear;
    case CST_P_MOTOR_LOCKED_ROTOR_RATIO:
        return (f & CST_NEED_KLOSS) != 0;
    case CST_P_MOTOR_RATED_CURRENT:
    case CST_P_MOTOR_START_TIME:
    case CST_P_MOTOR_CURVE:
        return (f & CST_NEED_INDUCTION) != 0;
    case CST_P_MOTOR_LOCKED_ROTOR_CURRENT:
    case CST_P_MOTOR_NO_LOAD_CURRENT: /* the (M4) estimate, unless the curve has currents */
        return (f & CST_NEED_INDUCTION) && isfinite(P(m, MOTOR_RATED_CURRENT)) &&
               !((f & CST_NEED_KLOSS) == 0 && m->curve.I);
    case CST_P_LOAD_TORQUE:
        return gear && (int)P(m, LOAD_MODEL) == CST_LOAD_TORQUE;
    case CST_P_LOAD_COULOMB_TORQUE:
    case CST_P_LOAD_VISCOUS:
    case CST_P_LOAD_GRAVITY_TORQUE:
        return (f & CST_NEED_CONVEYOR) != 0;
    case CST_P_LOCKUP_TOLERANCE:
        return gear && (int)P(m, LOCKUP_MODEL) == CST_LOCKUP_SWITCH;
    case CST_P_LOCKUP_MODEL:
        return gear;
    case CST_P_HTC_MAP_SCALING:
        return table;
    case CST_P_REFERENCE_AREA:
    case CST_P_REFERENCE_RADIUS:
        return table && (int)P(m, HTC_MAP_SCALING) == CST_HTC_MAP_EQUIVALENT;
    case CST_P_SUPPLY_PRESSURE:
    case CST_P_INITIAL_PRESSURE:
        return (f & CST_NEED_PRESSURE) != 0;
    case CST_P_FILL_TIME:
    case CST_P_FILL_PRESSURE:
    case CST_P_RELEASE_TIME:
    case CST_P_LOCKUP_PRESSURE:
        return ctrl == CST_CTRL_PRESSURE_PI;
    default:
        return 1;
    }
}

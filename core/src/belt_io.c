/*
 * The belt's doors (load.model = belt): its output rows and summary
 * (cstsim_belt.def), derived quantities, validation rules, state names, the
 * band of the solver's Jacobian and the error scales of its states.  The
 * physics is belt.c's.
 */
#include "internal.h"

#include <stdio.h>

#include <string.h>

#define IN_RANGE(i, n) ((i) >= 0 && (i) < (n))

static const struct {
    const char *name, *unit, *desc;
} BELT_OUTPUTS[] = {
#define CST_BELT_OUTPUT(id, name, unit, desc) {name, unit, desc},
#include "cstsim_belt.def"
#undef CST_BELT_OUTPUT
}, BELT_SUMMARY[] = {
#define CST_BELT_SUMMARY(id, name, unit, desc) {name, unit, desc},
#include "cstsim_belt.def"
#undef CST_BELT_SUMMARY
};

int cst_belt_output_count(void) { return CST_NUM_BELT_OUTPUTS; }
const char *cst_belt_output_name(int id)
{
    return IN_RANGE(id, CST_NUM_BELT_OUTPUTS) ? BELT_OUTPUTS[id].name : NULL;
}
const char *cst_belt_output_unit(int id)
{
    return IN_RANGE(id, CST_NUM_BELT_OUTPUTS) ? BELT_OUTPUTS[id].unit : NULL;
}
const char *cst_belt_output_description(int id)
{
    return IN_RANGE(id, CST_NUM_BELT_OUTPUTS) ? BELT_OUTPUTS[id].desc : NULL;
}
int cst_belt_summary_count(void) { return CST_NUM_BELT_SUMMARY; }
const char *cst_belt_summary_name(int id)
{
    return IN_RANGE(id, CST_NUM_BELT_SUMMARY) ? BELT_SUMMARY[id].name : NULL;
}
const char *cst_belt_summary_unit(int id)
{
    return IN_RANGE(id, CST_NUM_BELT_SUMMARY) ? BELT_SUMMARY[id].unit : NULL;
}
const char *cst_belt_summary_description(int id)
{
    return IN_RANGE(id, CST_NUM_BELT_SUMMARY) ? BELT_SUMMARY[id].desc : NULL;
}

static int elastic(const cst_model *m)
{
    return m->has_belt && m->load == CST_LOAD_BELT;
}

int cst_belt_profile_size(const cst_model *m)
{
    return m->initialized && elastic(m) ? 2 * m->belt.n : 0;
}

int cst_belt_positions(const cst_model *m, double *elements, double *nodes)
{
    const int np = cst_belt_profile_size(m);
    for (int i = 0; i < np; i++) {
        elements[i] = (i + 0.5) * m->belt.l;
        nodes[i] = i * m->belt.l;
    }
    return 0;
}

int cst_belt_set_rows(cst_model *m, double *rows, int max_rows)
{
    m->belt_rows = rows;
    m->belt_max_rows = rows ? max_rows : 0;
    return 0;
}

int cst_jacobian_structure(const cst_model *m, int *border, int *coupling, int *lower,
                           int *upper)
{
    if (!m->w)
        return CST_E_STATE;
    *border = m->w->ml >= 0 ? m->w->nb : -1;
    *coupling = m->w->ml >= 0 ? m->w->kc : -1;
    *lower = m->w->ml;
    *upper = m->w->mu;
    return 0;
}

/* ---- one row ------------------------------------------------------------------ */

/* a follower on its master's elastic belt, whose belt channels are its pulley's */
static int on_pulley(const cst_model *m)
{
    return m->host && m->drive_node > 0;
}

/* A follower's pulley: its belt speed, its force on the belt (braking forward, as
 * drive_force), the tight and slack sides and its Euler-Eytelwein margin; the
 * belt's other channels are the master's. */
static void pulley_channels(const cst_model *f, const double *y, double *out)
{
    const belt_line *b = &f->host->belt;
    const double wC = y[f->ix_wC];
    double t1, t2;
    drives_pulley_tensions(f, y, &t1, &t2);
    out[CST_BELT_BELT_SPEED] = -b->r * wC + 0.0;
    out[CST_BELT_DRIVE_FORCE] = drives_follower_torque(f, y, wC) / b->r;
    out[CST_BELT_T1] = t1;
    out[CST_BELT_T2] = t2;
    out[CST_BELT_SLIP_MARGIN] = belt_capstan_margin(drives_slip_limit(f), t1, t2);
}

/* The head pulley's tight and slack sides from the strands arriving at it (the
 * carry strand) and leaving it (D7, as on a follower's pulley: the leaving side
 * is the tight one while the drive holds the belt back), and its margin. */
static void head_sides(const belt_line *b, double t_in, double t_out, double *out)
{
    double t1, t2;
    belt_pulley_sides(t_in, t_out, &t1, &t2);
    out[CST_BELT_T1] = t1;
    out[CST_BELT_T2] = t2;
    out[CST_BELT_SLIP_MARGIN] = belt_slip_margin(b, t1, t2);
}

/* The belt channels at (t, y), and with profile the elements' tensions and
 * the nodes' speeds in travel order from the drive pulley. */
static void belt_channels(cst_model *m, double t, const double *y, double *out, double *profile)
{
    for (int i = 0; i < CST_NUM_BELT_OUTPUTS; i++)
        out[i] = NAN;
    if (on_pulley(m)) {
        pulley_channels(m, y, out);
        return;
    }
    alg a;
    if (!m->has_belt || model_eval(m, t, y, &a) != 0)
        return;
    const belt_line *b = &m->belt;
    const double v = -b->r * a.wC;
    const double drive = b->drives * a.tau[1] / b->r;
    out[CST_BELT_BELT_SPEED] = v + 0.0;
    out[CST_BELT_DRIVE_FORCE] = drive;
    if (!elastic(m)) {
        double t_in, t_out;
        belt_rigid_tensions(b, drive, v, m->m_car != CAR_STUCK, &t_in, &t_out);
        out[CST_BELT_TAIL_SPEED] = v + 0.0;
        head_sides(b, t_in, t_out, out);
        out[CST_BELT_MIN_TENSION_CARRY] = b->T0;
        out[CST_BELT_MIN_TENSION_RETURN] = dmin(t_out, b->T0);
        out[CST_BELT_MAX_TENSION] = dmax(t_in, b->T0);
        out[CST_BELT_TAKEUP_TENSION] = 2.0 * b->T0;
        return;
    }
    const double *yb = y + m->ix_belt;
    const int n = b->n;
    double *Tr = m->belt_T, *Tc = m->belt_T + n;
    belt_forces bf;
    belt_pins pins;
    const belt_pins *pin = drives_pins(m, y, &pins);
    belt_rhs(b, yb, v, pin, m->belt_T + 2 * n, Tr, Tc, &bf);
    double lo_r = Tr[0], lo_c = Tc[0], hi = dmax(Tr[0], Tc[0]);
    for (int k = 1; k < n; k++) {
        lo_r = dmin(lo_r, Tr[k]);
        lo_c = dmin(lo_c, Tc[k]);
        hi = dmax(hi, dmax(Tr[k], Tc[k]));
    }
    const double x = m->ix_x >= 0 ? y[m->ix_x] : 0.0;
    out[CST_BELT_TAIL_SPEED] = bf.v_tail;
    head_sides(b, bf.t1, bf.t2, out);
    out[CST_BELT_MIN_TENSION_CARRY] = lo_c;
    out[CST_BELT_MIN_TENSION_RETURN] = lo_r;
    out[CST_BELT_MAX_TENSION] = hi;
    out[CST_BELT_TAKEUP_POSITION] = x;
    out[CST_BELT_TAKEUP_TENSION] = Tr[n - 1] + Tc[n - 1];
    out[CST_BELT_BELT_KINETIC_ENERGY] = belt_kinetic_energy(b, yb, pin);
    out[CST_BELT_STRAIN_ENERGY] = belt_strain_energy(b, yb);
    out[CST_BELT_TAKEUP_ENERGY] = -b->F_w * x;
    out[CST_BELT_RESISTANCE_WORK] = y[m->ix_Wres];
    out[CST_BELT_DAMPING_WORK] = y[m->ix_Wdamp];
    out[CST_BELT_TAKEUP_FRICTION_WORK] = m->ix_Wfric >= 0 ? y[m->ix_Wfric] : 0.0;
    if (!profile)
        return;
    for (int k = 0; k < n; k++) {
        profile[k] = Tr[k];
        profile[2 * n - 1 - k] = Tc[k];
    }
    for (int i = 0; i < 2 * n; i++)
        profile[2 * n + i] = belt_speed_at(b, yb, v, pin, i);
}

void model_belt_outputs(cst_model *m, double t, const double *y, double *out)
{
    belt_channels(m, t, y, out, elastic(m) ? out + CST_NUM_BELT_OUTPUTS : NULL);
}

void model_belt_row(cst_model *m, int row, double t, const double *y)
{
    if (!m->belt_rows || !(m->has_belt || on_pulley(m)) || row >= m->belt_max_rows)
        return;
    const size_t width = (size_t)(CST_NUM_BELT_OUTPUTS + 2 * cst_belt_profile_size(m));
    model_belt_outputs(m, t, y, m->belt_rows + (size_t)row * width);
}

int cst_belt_get_outputs(const cst_model *m, double *out)
{
    if (!m->initialized)
        return CST_E_STATE;
    model_belt_outputs((cst_model *)m, m->w->t, m->w->y, out);
    return 0;
}

int cst_belt_get_channels(const cst_model *m, double *out)
{
    if (!m->initialized || !(m->has_belt || on_pulley(m)))
        return CST_E_STATE;
    belt_channels((cst_model *)m, m->w->t, m->w->y, out, NULL);
    return 0;
}

/* ---- the summary ------------------------------------------------------------------- */

/* the extremes of a pulley's tensions and its slip margin */
static void note_pulley(cst_model *m, double t, double t_prev, const double *o)
{
    double *s = m->belt_sum;
    s[CST_BS_PEAK_T1] = dmax(s[CST_BS_PEAK_T1], o[CST_BELT_T1]);
    s[CST_BS_MIN_T2] = dmin(s[CST_BS_MIN_T2], o[CST_BELT_T2]);
    if (o[CST_BELT_SLIP_MARGIN] < s[CST_BS_MIN_SLIP_MARGIN]) {
        s[CST_BS_MIN_SLIP_MARGIN] = o[CST_BELT_SLIP_MARGIN];
        s[CST_BS_MIN_SLIP_MARGIN_TIME] = t;
    }
    if (o[CST_BELT_SLIP_MARGIN] < 0.0)
        s[CST_BS_SLIP_DURATION] += t - t_prev;
    if (o[CST_BELT_T2] > 0.0)
        s[CST_BS_MAX_TENSION_RATIO] =
            dmax(s[CST_BS_MAX_TENSION_RATIO], o[CST_BELT_T1] / o[CST_BELT_T2]);
}

static void note_extremes(cst_model *m, double t, double t_prev, const double *o)
{
    double *s = m->belt_sum;
    if (o[CST_BELT_MAX_TENSION] > s[CST_BS_PEAK_TENSION]) {
        s[CST_BS_PEAK_TENSION] = o[CST_BELT_MAX_TENSION];
        s[CST_BS_PEAK_TENSION_TIME] = t;
    }
    if (o[CST_BELT_MIN_TENSION_CARRY] < s[CST_BS_MIN_TENSION_CARRY]) {
        s[CST_BS_MIN_TENSION_CARRY] = o[CST_BELT_MIN_TENSION_CARRY];
        s[CST_BS_MIN_TENSION_CARRY_TIME] = t;
    }
    if (o[CST_BELT_MIN_TENSION_RETURN] < s[CST_BS_MIN_TENSION_RETURN]) {
        s[CST_BS_MIN_TENSION_RETURN] = o[CST_BELT_MIN_TENSION_RETURN];
        s[CST_BS_MIN_TENSION_RETURN_TIME] = t;
    }
    note_pulley(m, t, t_prev, o);
    const double x = isnan(o[CST_BELT_TAKEUP_POSITION]) ? 0.0 : o[CST_BELT_TAKEUP_POSITION];
    s[CST_BS_TAKEUP_TRAVEL_MIN] = dmin(s[CST_BS_TAKEUP_TRAVEL_MIN], x);
    s[CST_BS_TAKEUP_TRAVEL_MAX] = dmax(s[CST_BS_TAKEUP_TRAVEL_MAX], x);
    if (isnan(s[CST_BS_TAIL_START_TIME]) && o[CST_BELT_TAIL_SPEED] > 10.0 * m->belt.v_creep)
        s[CST_BS_TAIL_START_TIME] = t;
}

void model_belt_start(cst_model *m, const double *y)
{
    double *s = m->belt_sum;
    for (int i = 0; i < CST_NUM_BELT_SUMMARY; i++)
        s[i] = NAN;
    if (on_pulley(m)) { /* a follower: its pulley's part of the summary, the rest NaN */
        s[CST_BS_PEAK_T1] = s[CST_BS_MAX_TENSION_RATIO] = -INFINITY;
        s[CST_BS_MIN_T2] = s[CST_BS_MIN_SLIP_MARGIN] = INFINITY;
        s[CST_BS_SLIP_DURATION] = 0.0;
        double o[CST_NUM_BELT_OUTPUTS];
        belt_channels(m, m->t0, y, o, NULL);
        note_pulley(m, m->t0, m->t0, o);
        return;
    }
    if (!m->has_belt)
        return;
    s[CST_BS_PEAK_TENSION] = s[CST_BS_PEAK_T1] = s[CST_BS_MAX_TENSION_RATIO] = -INFINITY;
    s[CST_BS_MIN_T2] = s[CST_BS_MIN_TENSION_CARRY] = s[CST_BS_MIN_TENSION_RETURN] = INFINITY;
    s[CST_BS_MIN_SLIP_MARGIN] = s[CST_BS_TAKEUP_TRAVEL_MIN] = INFINITY;
    s[CST_BS_TAKEUP_TRAVEL_MAX] = -INFINITY;
    s[CST_BS_SLIP_DURATION] = 0.0;
    double o[CST_NUM_BELT_OUTPUTS];
    belt_channels(m, m->t0, y, o, NULL);
    note_extremes(m, m->t0, m->t0, o);
}

void model_belt_note(cst_model *m, double t, double t_prev, const double *y)
{
    const int pulley = on_pulley(m);
    if (!m->has_belt && !pulley)
        return;
    double o[CST_NUM_BELT_OUTPUTS];
    belt_channels(m, t, y, o, NULL);
    if (pulley)
        note_pulley(m, t, t_prev, o);
    else
        note_extremes(m, t, t_prev, o);
}

int cst_belt_get_summary(const cst_model *m, double *out)
{
    if (!m->initialized)
        return CST_E_STATE;
    memcpy(out, m->belt_sum, sizeof m->belt_sum);
    return 0;
}

/* ---- solver layout ----------------------------------------------------------------- */

/* Elongations on the steady running tension's, speeds on the belt's speed;
 * the quadratures on the power of all the drives. */
void belt_error_scales(const cst_model *m, double speed_scale, double power_scale, double *sc,
                       int *jac_skip)
{
    const belt_line *b = &m->belt;
    const double e = dmax(b->T_steady, b->T0) / b->k;
    const double v = b->v_nominal > 0.0 ? b->v_nominal : dmax(b->r * speed_scale, 1e-3);
    const int nb = belt_state_count(b);
    for (int i = 0; i < nb; i++) {
        const int j = i % 4;
        sc[m->ix_belt + i] = j < 2 && i < 4 * b->n - 2 ? e : v;
    }
    const int q[] = {m->ix_Wres, m->ix_Wdamp, m->ix_Wfric};
    for (int k = 0; k < 3; k++) {
        if (q[k] < 0)
            continue;
        sc[q[k]] = power_scale * b->drives;
        jac_skip[q[k]] = 1;
    }
    if (m->ix_x >= 0) {
        sc[m->ix_x] = dmax(2.0 * b->L * e / b->l, 1e-3);
        jac_skip[m->ix_x] = 1;
    }
}

const char *belt_state_name(const cst_model *m, int i)
{
    if (i == m->ix_Wres)
        return "resistance_work";
    if (i == m->ix_Wdamp)
        return "damping_work";
    if (i == m->ix_Wfric)
        return "takeup_friction_work";
    if (i == m->ix_x)
        return "takeup_position";
    if (m->ix_belt < 0 || i < m->ix_belt || i >= m->ix_belt + belt_state_count(&m->belt))
        return "?";
    const int j = i - m->ix_belt, n = m->belt.n;
    if (j == 4 * (n - 1) + 2)
        return "belt speed at the tail pulley";
    if (j == 4 * (n - 1) + 3)
        return "take-up carriage speed";
    /* element k's elongations, node k + 1's speeds (cst_belt.h), named with their
     * number so that every state's name is its own */
    static const char *const kinds[] = {"belt elongation, element %d (return strand)",
                                        "belt elongation, element %d (carry strand)",
                                        "belt speed, node %d (return strand)",
                                        "belt speed, node %d (carry strand)"};
    char *buf = ((cst_model *)m)->state_name; /* valid until the next call */
    snprintf(buf, sizeof m->state_name, kinds[j % 4], j / 4 + (j % 4 >= 2));
    return buf;
}

/* ---- derived quantities, rules ------------------------------------------------------ */

void belt_derived(const cst_model *m, double *out)
{
    if (m->host) { /* a follower: its pulley's slip limit; the belt is the master's */
        if (on_pulley(m))
            out[CST_D_BELT_SLIP_LIMIT] = drives_slip_limit(m);
        return;
    }
    const belt_line *b = &m->belt;
    double J, coulomb, viscous, gravity, breakaway;
    belt_rigid_load(b, &J, &coulomb, &viscous, &gravity, &breakaway);
    out[CST_D_BELT_MASS] = b->mass;
    out[CST_D_BELT_INERTIA] = J;
    out[CST_D_BELT_RUNNING_RESISTANCE] = b->F_run;
    out[CST_D_BELT_LIFT_RESISTANCE] = b->F_grav;
    out[CST_D_BELT_BREAKAWAY_RESISTANCE] = b->kb * b->F_run;
    out[CST_D_BELT_TAKEUP_TENSION] = b->T0;
    out[CST_D_BELT_STEADY_TENSION] = drives_steady_tension(m); /* of the drive arrangement */
    out[CST_D_BELT_NOMINAL_SPEED] = b->v_nominal;
    out[CST_D_BELT_SLIP_LIMIT] = b->slip_limit;
    out[CST_D_BELT_SAG_CARRY] = b->sag_carry;
    out[CST_D_BELT_SAG_RETURN] = b->sag_return;
    if (!elastic(m))
        return;
    out[CST_D_BELT_EA] = b->EA;
    out[CST_D_BELT_WAVE_CARRY] = b->wave_carry;
    out[CST_D_BELT_WAVE_RETURN] = b->wave_return;
    out[CST_D_BELT_DAMPING_TIME] = b->tau_d;
}

static int is_belt(const cst_model *m)
{
    return (int)P(m, KINEMATICS) == CST_KIN_GEARBOX && (int)P(m, LOAD_MODEL) == CST_LOAD_BELT;
}

void belt_check(const cst_model *m, problems *pr)
{
    if (!is_belt(m))
        return;
    const double n = P(m, BELT_ELEMENTS);
    if (!(n == floor(n) && n <= CST_BELT_MAX_ELEMENTS))
        problem(pr, "belt.elements", "must be a whole number from 0 (rigid) to %d (got %g)",
                CST_BELT_MAX_ELEMENTS, n);
    if (P(m, BELT_LENGTH_COEFFICIENT) < 1.0)
        problem(pr, "belt.length_coefficient",
                "must be at least 1 (C = (main + secondary) / main resistance, got %g)",
                P(m, BELT_LENGTH_COEFFICIENT));
    if (P(m, BELT_BREAKAWAY_FACTOR) < 1.0)
        problem(pr, "belt.breakaway_factor",
                "must be at least 1 (static over running resistance, got %g)",
                P(m, BELT_BREAKAWAY_FACTOR));
    if (P(m, BELT_PULLEY_RADIUS) > 5.0)
        problem(pr, "belt.pulley_radius",
                "must be at most 5 m (got %g m): a drive pulley is a few decimetres to about "
                "a metre in radius",
                P(m, BELT_PULLEY_RADIUS));
    if (!(fabs(P(m, BELT_LIFT)) < P(m, BELT_LENGTH)))
        problem(pr, "belt.lift", "must be smaller than belt.length in size (%g m, %g m)",
                P(m, BELT_LIFT), P(m, BELT_LENGTH));
    if (n >= 1.0 && isnan(P(m, BELT_EA)) &&
        (isnan(P(m, BELT_CORD_RATING)) || isnan(P(m, BELT_WIDTH))))
        problem(pr, "belt.ea",
                "is needed by the elastic belt (or belt.cord_rating and belt.width) but not given");
    if ((int)P(m, MOTOR_MODEL) == CST_MOTOR_SPEED_SOURCE &&
        (int)P(m, CLUTCH_CONTROL) == CST_CTRL_TORQUE_PI)
        problem(pr, "load.model", "a belt with a torque-PI clutch needs motor.model = PI");
}

int belt_param_used(const cst_model *m, int id)
{
    if (!is_belt(m))
        return 0;
    const int el = P(m, BELT_ELEMENTS) >= 1.0;
    switch (id) {
    case CST_P_BELT_EA:
    case CST_P_BELT_LOSS_FACTOR:
    case CST_P_BELT_TAKEUP:
    case CST_P_BELT_TAKEUP_MASS:
    case CST_P_BELT_TAKEUP_FRICTION:
    case CST_P_BELT_CREEP_SPEED:
    case CST_P_BELT_STRIBECK_SPEED:
        return el;
    case CST_P_BELT_CORD_RATING:
    case CST_P_BELT_WIDTH:
        return el && isnan(P(m, BELT_EA));
    default:
        return 1;
    }
}

/*
 * The belt's doors (load.model = belt): its derived quantities and its
 * validation rules.  The physics is belt.c's.
 */
#include "internal.h"

void belt_derived(const cst_model *m, double *out)
{
    const belt_line *b = &m->belt;
    double J, coulomb, viscous, gravity, breakaway;
    belt_rigid_load(b, &J, &coulomb, &viscous, &gravity, &breakaway);
    out[CST_D_BELT_MASS] = b->mass;
    out[CST_D_BELT_INERTIA] = J;
    out[CST_D_BELT_RUNNING_RESISTANCE] = b->F_run;
    out[CST_D_BELT_LIFT_RESISTANCE] = b->F_grav;
    out[CST_D_BELT_BREAKAWAY_RESISTANCE] = b->kb * b->F_run;
    out[CST_D_BELT_TAKEUP_TENSION] = b->T0;
    out[CST_D_BELT_STEADY_TENSION] = b->T_steady;
    out[CST_D_BELT_NOMINAL_SPEED] = b->v_nominal;
    out[CST_D_BELT_SLIP_LIMIT] = b->slip_limit;
    out[CST_D_BELT_SAG_CARRY] = b->sag_carry;
    out[CST_D_BELT_SAG_RETURN] = b->sag_return;
}

static int is_belt(const cst_model *m)
{
    return (int)P(m, KINEMATICS) == CST_KIN_GEARBOX && (int)P(m, LOAD_MODEL) == CST_LOAD_BELT;
}

void belt_check(const cst_model *m, problems *pr)
{
    if (!is_belt(m))
        return;
    if (P(m, BELT_LENGTH_COEFFICIENT) < 1.0)
        problem(pr, "belt.length_coefficient",
                "must be at least 1 (C = (main + secondary) / main resistance, got %g)",
                P(m, BELT_LENGTH_COEFFICIENT));
    if (P(m, BELT_BREAKAWAY_FACTOR) < 1.0)
        problem(pr, "belt.breakaway_factor",
                "must be at least 1 (static over running resistance, got %g)",
                P(m, BELT_BREAKAWAY_FACTOR));
    if (!(fabs(P(m, BELT_LIFT)) < P(m, BELT_LENGTH)))
        problem(pr, "belt.lift", "must be smaller than belt.length in size (%g m, %g m)",
                P(m, BELT_LIFT), P(m, BELT_LENGTH));
    if ((int)P(m, MOTOR_MODEL) == CST_MOTOR_SPEED_SOURCE &&
        (int)P(m, CLUTCH_CONTROL) == CST_CTRL_TORQUE_PI)
        problem(pr, "load.model", "a belt with a torque-PI clutch needs motor.model = PI");
}

int belt_param_used(const cst_model *m, int id)
{
    (void)id;
    return is_belt(m);
}

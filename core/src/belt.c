/*
 * The conveyor belt behind the drive pulley (load.model = belt); see
 * cst_belt.h for the element and state layout, docs/model.md section 11 for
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
 * on load.c's conveyor with exact static friction.
 */
#include "internal.h"

static const double GRAVITY = 9.80665; /* standard gravity [m/s^2] */

/* The constants of the belt from the parameter values p (indexed by
 * CST_P_*); w_carrier_nominal is the carrier's speed with the ring held. */
void belt_setup(belt_line *b, const double *p, double w_carrier_nominal)
{
    const double g = GRAVITY;
    b->drives = (int)p[CST_P_BELT_DRIVES];
    b->L = p[CST_P_BELT_LENGTH];
    b->r = p[CST_P_BELT_PULLEY_RADIUS];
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

    b->T0 = 0.5 * p[CST_P_BELT_TAKEUP_FORCE];
    b->J_tail = p[CST_P_BELT_TAIL_PULLEY_INERTIA];
    b->J_drive = p[CST_P_BELT_DRIVE_PULLEY_INERTIA];

    b->mass = b->L * (b->m_carry + b->m_return) + b->J_tail / (b->r * b->r);
    b->F_run = b->L * (b->R_carry + b->R_return);
    b->F_grav = b->L * (b->G_carry + b->G_return); /* = g H m'_G */

    b->slip_limit = exp(p[CST_P_BELT_PULLEY_FRICTION] * p[CST_P_BELT_WRAP_ANGLE]);
    const double sag = 8.0 * p[CST_P_BELT_SAG_RATIO];
    b->sag_carry = (mB + mG) * g * p[CST_P_BELT_CARRY_SPACING] / sag;
    b->sag_return = mB * g * p[CST_P_BELT_RETURN_SPACING] / sag;
    b->v_nominal = b->r * fabs(w_carrier_nominal);
    /* steady running with the take-up at the tail: the carry strand's tension
     * rises from T_0 at the tail by its resistances and lift to T_1 */
    b->T_steady = b->T0 + b->L * (b->R_carry + b->kv * b->v_nominal + b->G_carry);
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

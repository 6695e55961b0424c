/*
 * The load on the carrier.  load.model = torque is a given torque (a constant
 * or an input, applied in model.c); load.model = conveyor is a rigid belt
 * reflected to the carrier: running resistance (Coulomb and viscous) and the
 * lift of an incline while it moves, and static friction that holds it until
 * the drive exceeds the breakaway torque.  Moving forward, backward or stuck
 * is a discrete mode (CAR_*); the carrier turns negative when the belt runs
 * forward.  Torques brake forward motion when positive.
 */
#include "internal.h"

/* Resistance of the moving belt. [N m] from [rad/s] */
double load_conveyor_torque(const conveyor *c, int mode, double w_carrier)
{
    const double sgn = mode == CAR_FORWARD ? 1.0 : -1.0;
    return c->gravity + sgn * c->coulomb + c->viscous * (-w_carrier);
}

/* Event function of the mode: while stuck, >= 0 as long as static friction
 * holds the torque the drive puts on the belt (tau_load is the reaction that
 * holds the carrier); while moving, >= 0 until the carrier stops. */
double load_conveyor_event(const conveyor *c, int mode, double tau_load, double w_carrier)
{
    if (mode == CAR_STUCK)
        return c->breakaway - fabs(tau_load - c->gravity);
    return (mode == CAR_FORWARD ? -1.0 : 1.0) * w_carrier;
}

/* The belt breaks away: the direction the drive pushes it. */
int load_conveyor_start(const conveyor *c, double tau_held)
{
    return tau_held - c->gravity >= 0.0 ? CAR_FORWARD : CAR_BACKWARD;
}

/* The carrier has stopped, with tau_held the torque that would hold it: it
 * sticks if static friction can hold that, else it turns on the other way. */
int load_conveyor_stop(const conveyor *c, double tau_held)
{
    const double need = tau_held - c->gravity;
    if (fabs(need) <= c->breakaway)
        return CAR_STUCK;
    return need >= 0.0 ? CAR_FORWARD : CAR_BACKWARD;
}

/* Mode of a belt starting at the carrier speed w_carrier. */
int load_conveyor_initial_mode(double w_carrier)
{
    return w_carrier < 0.0 ? CAR_FORWARD : (w_carrier > 0.0 ? CAR_BACKWARD : CAR_STUCK);
}

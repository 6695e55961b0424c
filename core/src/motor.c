/*
 * The motor at the input shaft.  Three models (motor.model): an ideal speed
 * source (the sun's acceleration is held at zero and the gearbox gives the
 * torque, Eq. 3.17), a torque input, or the PI speed controller below with a
 * torque limit in both directions.  The motor turns positive; Eqs. 3.2 and
 * 3.5 (gearbox.c) carry its speed and torque to the sun.
 */
#include "internal.h"

/* PI speed controller: error e = w_ref - omega_in, raw output u = Kp e + I,
 * torque = u limited to [-limit, limit] in the PI's saturation mode. [N m] */
double motor_pi_torque(const pi_gains *g, double w_ref, double w_input, double integrator,
                       int mode, double *error, double *raw)
{
    *error = w_ref - w_input;
    *raw = g->kp * *error + integrator;
    return pi_output(*raw, g->lo, g->hi, mode);
}

/*
 * PI controllers with a limited output and back-calculation anti-windup
 * (thesis Ch. 5).  The saturation state is a discrete mode switched by
 * located events, so the output is a smooth function of the state within each
 * step:
 *   FREE:        output = raw,       dI/dt = Ki e
 *   HIGH / LOW:  output = the limit, dI/dt = Ki e + (limit - raw) / T_t
 * with the tracking time T_t = Kp / Ki.  The tracking term vanishes on the
 * limit itself, so the vector field is continuous across the switching
 * surface and the controller cannot chatter between the modes (clamping the
 * integrator instead can: with the error still pushing outward, the raw
 * output re-enters the limit the instant the integrator is released).
 */
#include "internal.h"

double pi_output(double raw, double lo, double hi, int mode)
{
    if (mode == PI_HIGH)
        return hi;
    if (mode == PI_LOW)
        return lo;
    return raw;
}

double pi_event(double raw, double lo, double hi, int mode)
{
    if (mode == PI_HIGH)
        return raw - hi;
    if (mode == PI_LOW)
        return lo - raw;
    const double to_hi = hi - raw, to_lo = raw - lo;
    return to_hi < to_lo ? to_hi : to_lo;
}

double pi_integrator_rate(double ki_e, double raw, double lo, double hi, double t_track,
                          int mode)
{
    if (mode == PI_HIGH)
        return ki_e + (hi - raw) / t_track;
    if (mode == PI_LOW)
        return ki_e + (lo - raw) / t_track;
    return ki_e;
}

double pi_tracking_time(double kp, double ki)
{
    return kp > 0.0 && ki > 0.0 ? kp / ki : 1.0;
}

int pi_switch(double raw, double lo, double hi, int mode)
{
    if (mode != PI_FREE)
        return PI_FREE;
    return (hi - raw) < (raw - lo) ? PI_HIGH : PI_LOW;
}

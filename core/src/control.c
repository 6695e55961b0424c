/*
 * PI controllers with clamping anti-windup (thesis Ch. 5).  The saturation
 * state is a discrete mode switched by located events, so the output is a
 * smooth function of the state within each step:
 *   FREE: output = raw, the integrator runs;
 *   HIGH / LOW: output = the limit, the integrator is held.
 * The controller leaves a limit when the raw output (proportional part plus
 * the held integrator) comes back inside it.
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

int pi_switch(double raw, double lo, double hi, int mode)
{
    if (mode != PI_FREE)
        return PI_FREE;
    return (hi - raw) < (raw - lo) ? PI_HIGH : PI_LOW;
}

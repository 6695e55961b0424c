/*
 * Control of a start (thesis Ch. 5): the PI controllers, the ring-speed
 * reference, the valve's pressure command sequence and the actuator lag.
 *
 * PI controllers have a limited output and back-calculation anti-windup.  The saturation state is a discrete mode switched by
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

double pi_rate(const pi_gains *g, double e, double u, int mode)
{
    return pi_integrator_rate(g->ki * e, u, g->lo, g->hi, pi_tracking_time(g->kp, g->ki), mode);
}

double pi_bumpless_integrator(const pi_gains *g, double output, double e)
{
    return output - g->kp * e;
}

/* ---- ring-speed reference ------------------------------------------------- */

/* The ring-speed reference of a start: the free ring speed (carrier at rest,
 * motor at speed) until ramp_start, then a fall to zero.  Written as the
 * belt's fraction of full speed b, w_ref = w_free (1 - b):
 *   pre-tension  ramp_start .. t1 = ramp_start + tp: b = bp (t - ramp_start) / tp
 *   main ramp    t1 .. t1 + T: b = bp + (1 - bp) s(u), u = (t - t1) / T, with
 *                s(u) = u (linear) or (1 - cos(pi u)) / 2 (s-curve)
 *   after        b = 1
 * With no pre-tension and the linear shape this is the thesis's ramp; a step
 * for T = 0.  The piece is chosen by the anchor time, since the pieces' ends
 * are breakpoints. [rad/s] */
double ring_reference_ramp(const ring_ramp *r, double w_free, double t, double anchor)
{
    if (!isfinite(r->start) || anchor < r->start)
        return w_free;
    const double t1 = r->start + r->pre_time;
    if (r->pre_time > 0.0 && anchor < t1)
        return w_free * (1.0 - r->pre_speed * (t - r->start) / r->pre_time);
    if (r->time > 0.0 && anchor < t1 + r->time) {
        const double u = (t - t1) / r->time;
        if (r->shape == CST_RAMP_S_CURVE) {
            const double b = r->pre_speed + (1.0 - r->pre_speed) * 0.5 * (1.0 - cos(CST_PI * u));
            return w_free * (1.0 - b);
        }
        if (r->pre_speed == 0.0)
            return w_free * (1.0 - (t - r->start) / r->time); /* the thesis's expression */
        return w_free * (1.0 - r->pre_speed - (1.0 - r->pre_speed) * u);
    }
    return 0.0;
}

/* ---- valve and actuator --------------------------------------------------------- */

/* Phase of the start sequence at the anchor time; each phase sets the valve's
 * pressure command:
 *   VALVE_RELEASED  from release_time: 0, the start is over
 *   VALVE_LOCKUP    while the clutch holds the ring: the lockup pressure
 *   VALVE_CLOSED    before fill_time: 0
 *   VALVE_FILL      until ramp_start: the fill pressure
 *   VALVE_RAMP      the ring-speed PI (fill pressure + Kp e + I) */
int valve_phase(const valve_sequence *v, double anchor, int locked)
{
    if (anchor >= v->release_time)
        return VALVE_RELEASED;
    if (locked)
        return VALVE_LOCKUP;
    if (anchor < v->fill_time)
        return VALVE_CLOSED;
    if (!(anchor >= v->ramp_start)) /* also while no ramp is set */
        return VALVE_FILL;
    return VALVE_RAMP;
}

/* The valve's pressure command in a phase of the sequence: 0 (closed,
 * released), the fill pressure, the ring-speed PI's output pi_out (ramp) or the
 * lockup pressure, limited to [0, supply]. [Pa] */
double valve_command(const valve_sequence *v, int phase, double pi_out)
{
    double command = 0.0;
    if (phase == VALVE_LOCKUP)
        command = v->lockup_pressure;
    else if (phase == VALVE_FILL)
        command = v->fill_pressure;
    else if (phase == VALVE_RAMP)
        command = pi_out;
    return valve_limit(command, v->supply_pressure);
}

/* The valve passes commands in [0, supply]. [Pa] */
double valve_limit(double command, double supply_pressure)
{
    return dmin(dmax(command, 0.0), supply_pressure);
}

/* First-order lag of the clutch pressure behind the valve command. [Pa/s] */
double actuator_pressure_rate(double command, double pressure, double time_constant)
{
    return (command - pressure) / time_constant;
}

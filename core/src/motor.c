/*
 * The motor at the input shaft.  Four models (motor.model): an ideal speed
 * source (the sun's acceleration is held at zero and the gearbox gives the
 * torque, Eq. 3.17), a torque input, the PI speed controller below with a
 * torque limit in both directions, or an induction motor on the line, whose
 * torque follows its speed along a Kloss curve (docs/model.md section 13).
 * The motor turns positive; Eqs. 3.2 and 3.5 (gearbox.c) carry its speed and
 * torque to the sun.
 */
#include "internal.h"

#include <stdio.h>
#include <string.h>

/* PI speed controller: error e = w_ref - omega_in, raw output u = Kp e + I,
 * torque = u limited to [-limit, limit] in the PI's saturation mode. [N m] */
double motor_pi_torque(const pi_gains *g, double w_ref, double w_input, double integrator,
                       int mode, double *error, double *raw)
{
    *error = w_ref - w_input;
    *raw = g->kp * *error + integrator;
    return pi_output(*raw, g->lo, g->hi, mode);
}

/* ---- induction motor ------------------------------------------------------------- */

/* The Kloss curve through its breakdown point (s_b, T_b) with the shape
 * factor eps (0: the simple Kloss formula), as a fraction of T_b:
 *   T / T_b = 2 (1 + eps) s s_b / (s^2 + s_b^2 + 2 eps s_b |s|),
 * odd in s, so that above synchronous speed the motor brakes as a generator. */
static double kloss(double s, double s_b, double eps)
{
    return 2.0 * (1.0 + eps) * s * s_b / (s * s + s_b * s_b + 2.0 * eps * s_b * fabs(s));
}

/* eps that puts the rated point (s_n, 1 / lambda of T_b) on the curve of breakdown
 * slip s_b: from 2 lambda (1 + eps) = x + 2 eps, x = s_n / s_b + s_b / s_n */
static double kloss_eps(double s_n, double s_b, double lambda)
{
    return (s_n / s_b + s_b / s_n - 2.0 * lambda) / (2.0 * lambda - 2.0);
}

/* Set up the curve from the nameplate and datasheet: synchronous and rated
 * speeds [rad/s], rated power [W], breakdown and locked-rotor torques over the
 * rated torque (the latter NaN: the simple Kloss curve), rated current [A],
 * locked-rotor and no-load currents over it (NaN rated current: no current).
 * Returns 0, or 1 with the reason in why (the parameter it concerns first). */
int induction_setup(induction_motor *im, const induction_data *d, char *why, int size)
{
    memset(im, 0, sizeof *im);
    im->w_sync = d->w_sync;
    im->start = d->start_time;
    const double s_n = (d->w_sync - d->w_rated) / d->w_sync;
    const double lambda = d->breakdown_ratio, mu = d->locked_rotor_ratio;
    if (!(s_n > 0.0 && s_n < 1.0)) {
        snprintf(why, (size_t)size,
                 "motor.synchronous_speed\tmust be above motor.speed, the rated speed (got %g and "
                 "%g rad/s)",
                 d->w_sync, d->w_rated);
        return 1;
    }
    if (!(lambda > 1.0)) {
        snprintf(why, (size_t)size,
                 "motor.breakdown_torque_ratio\tmust be > 1: the breakdown torque is the curve's "
                 "largest (got %g)",
                 lambda);
        return 1;
    }
    im->T_rated = d->P_rated / d->w_rated;
    im->T_b = lambda * im->T_rated;
    im->s_n = s_n;
    if (isnan(mu)) { /* simple Kloss: eps = 0, x = 2 lambda */
        im->s_b = s_n * (lambda + sqrt(lambda * lambda - 1.0));
        im->eps = 0.0;
    } else {
        /* T(1) grows from 0 (s_b -> s_n) to T_b (s_b = 1) with s_b: bisect for mu */
        if (!(mu > 0.0 && mu <= lambda)) {
            snprintf(why, (size_t)size,
                     "motor.locked_rotor_torque_ratio\tmust be in (0, breakdown_torque_ratio = "
                     "%g] (got %g)",
                     lambda, mu);
            return 1;
        }
        double lo = s_n * (1.0 + 1e-12), hi = 1.0;
        for (int i = 0; i < 200 && hi - lo > 1e-15; i++) {
            const double mid = 0.5 * (lo + hi);
            const double t1 = lambda * kloss(1.0, mid, kloss_eps(s_n, mid, lambda));
            if (t1 < mu)
                lo = mid;
            else
                hi = mid;
        }
        im->s_b = 0.5 * (lo + hi);
        im->eps = kloss_eps(s_n, im->s_b, lambda);
    }
    /* near synchronous speed the curve rises as T = 2 T_b (1 + eps) s / s_b; a motor's
     * runs nearly straight up to its rated point, about T_n s / s_n. A curve more
     * than 20 times steeper is flat at the rated point (T(s_n) next to T_b): a relay,
     * not a motor, and no solver steps it in reasonable time */
    const double steep = 2.0 * lambda * (1.0 + im->eps) * s_n / im->s_b;
    if (steep > 20.0) {
        snprintf(why, (size_t)size,
                 "motor.breakdown_torque_ratio\tand motor.locked_rotor_torque_ratio give a "
                 "curve that is flat at the rated point (%.3g and %.3g: its slope at "
                 "synchronous speed is %.3g times T_n / s_n, at most 20); datasheets give "
                 "breakdown torques of 1.6-3 times rated",
                 lambda, mu, steep);
        return 1;
    }
    if (im->s_b > 1.0 && isnan(mu)) {
        snprintf(why, (size_t)size,
                 "motor.breakdown_torque_ratio\tputs the breakdown slip beyond standstill (s_b = "
                 "%g): give motor.locked_rotor_torque_ratio",
                 im->s_b);
        return 1;
    }
    /* current: I^2 = I_0^2 + K^2 s^2 / (s^2 + s_i^2), the rotor branch of the
     * equivalent circuit with the magnetising current in quadrature, through
     * the no-load (s = 0), rated (s_n) and locked-rotor (s = 1) currents */
    im->I0_sq = -1.0;
    if (isfinite(d->I_rated)) {
        const double In2 = d->I_rated * d->I_rated;
        const double Ilr2 = In2 * d->locked_rotor_current_ratio * d->locked_rotor_current_ratio;
        const double I02 = In2 * d->no_load_current_ratio * d->no_load_current_ratio;
        const double q = (In2 - I02) / (Ilr2 - I02);
        if (!(d->no_load_current_ratio >= 0.0 && d->no_load_current_ratio < 1.0 &&
              d->locked_rotor_current_ratio > 1.0 && q > s_n * s_n)) {
            snprintf(why, (size_t)size,
                     "motor.locked_rotor_current_ratio\tand motor.no_load_current_ratio give no "
                     "current curve (need no-load < 1 < locked-rotor ratio and the rated current "
                     "above the rotor branch at the rated slip; got %g and %g)",
                     d->locked_rotor_current_ratio, d->no_load_current_ratio);
            return 1;
        }
        im->si_sq = s_n * s_n * (1.0 - q) / (q - s_n * s_n);
        im->K_sq = (Ilr2 - I02) * (1.0 + im->si_sq);
        im->I0_sq = I02;
    }
    return 0;
}

/* The induction motor's data among the parameter values p (indexed by CST_P_*). */
induction_data induction_data_from(const double *p)
{
    return (induction_data){p[CST_P_MOTOR_SYNCHRONOUS_SPEED],
                            p[CST_P_MOTOR_SPEED],
                            p[CST_P_MOTOR_RATED_POWER],
                            p[CST_P_MOTOR_BREAKDOWN_RATIO],
                            p[CST_P_MOTOR_LOCKED_ROTOR_RATIO],
                            p[CST_P_MOTOR_RATED_CURRENT],
                            p[CST_P_MOTOR_LOCKED_ROTOR_CURRENT],
                            p[CST_P_MOTOR_NO_LOAD_CURRENT],
                            p[CST_P_MOTOR_START_TIME]};
}

/* whether the motor is on the line at the anchor (the last breakpoint) */
int induction_on(const induction_motor *im, double anchor)
{
    return isnan(im->start) || anchor >= im->start;
}

/* slip s = (w_sync - w) / w_sync at the motor speed w [rad/s] */
static double induction_slip(const induction_motor *im, double w)
{
    return (im->w_sync - w) / im->w_sync;
}

/* torque at the motor shaft [N m], motoring positive */
double induction_torque(const induction_motor *im, double w)
{
    return im->T_b * kloss(induction_slip(im, w), im->s_b, im->eps);
}

/* current [A] from the curve (0 without current data) */
double induction_current(const induction_motor *im, double w)
{
    if (im->I0_sq < 0.0)
        return 0.0;
    const double s = induction_slip(im, w), s2 = s * s;
    return sqrt(im->I0_sq + im->K_sq * s2 / (s2 + im->si_sq));
}

/* The speed [rad/s] at which the motor gives torque T on the curve's stable
 * branch (|s| < s_b), or NaN if |T| exceeds the breakdown torque. */
double induction_speed_for_torque(const induction_motor *im, double T)
{
    if (!(fabs(T) < im->T_b))
        return NAN;
    double lo = -im->s_b, hi = im->s_b; /* the torque rises with s on it */
    for (int i = 0; i < 200 && hi - lo > 1e-16; i++) {
        const double mid = 0.5 * (lo + hi);
        if (im->T_b * kloss(mid, im->s_b, im->eps) < T)
            lo = mid;
        else
            hi = mid;
    }
    return im->w_sync * (1.0 - 0.5 * (lo + hi));
}

/*
 * The motor at the input shaft.  Four models (motor.model): an ideal speed
 * source (the sun's acceleration is held at zero and the gearbox gives the
 * torque, Eq. 3.17), a torque input, the PI speed controller below with a
 * torque limit in both directions, or an induction motor on the line, whose
 * torque follows its speed along a Kloss curve or along a curve given as points
 * (docs/model.md section 13).
 * The motor turns positive; Eqs. 3.2 and 3.5 (gearbox.c) carry its speed and
 * torque to the sun.
 */
#include "internal.h"

#include <stdio.h>
#include <stdlib.h>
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

/* ---- a curve given as points (motor.curve = table) -------------------------------- */

/* the largest slip a curve may reach: the motor turned backwards at synchronous speed */
#define CURVE_MAX_SLIP 2.0

static int sign_of(double x)
{
    return (x > 0.0) - (x < 0.0);
}

/* The slope at an end of the monotone cubic from the secants m0 next to the end
 * and m1 after it, over the intervals h0 and h1: the one-sided three-point
 * formula, zero where it points against m0, and at most 3 m0 where the data turn
 * (which keeps the end piece monotone; Moler, Numerical Computing with MATLAB,
 * section 3.6). */
static double pchip_end_slope(double h0, double h1, double m0, double m1)
{
    double d = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1);
    if (sign_of(d) != sign_of(m0))
        d = 0.0;
    else if (sign_of(m0) != sign_of(m1) && fabs(d) > 3.0 * fabs(m0))
        d = 3.0 * m0;
    return d;
}

/* The slopes d[k] at the points of the monotone piecewise cubic Hermite
 * interpolant through (x[k], y[k]) (Fritsch and Carlson 1980, the slopes as
 * Fritsch and Butland's weighted harmonic mean of the secants): zero at a local
 * extremum of the data, so that every piece runs monotonically between the values
 * at its ends; two points give the straight line. */
static void pchip_slopes(const double *x, const double *y, double *d, int n)
{
    if (n == 2) {
        d[0] = d[1] = (y[1] - y[0]) / (x[1] - x[0]);
        return;
    }
    for (int k = 1; k < n - 1; k++) {
        const double h0 = x[k] - x[k - 1], h1 = x[k + 1] - x[k];
        const double m0 = (y[k] - y[k - 1]) / h0, m1 = (y[k + 1] - y[k]) / h1;
        if (sign_of(m0) != sign_of(m1) || m0 == 0.0 || m1 == 0.0) {
            d[k] = 0.0;
        } else {
            const double w1 = 2.0 * h1 + h0, w2 = h1 + 2.0 * h0;
            d[k] = 1.0 / ((w1 / m0 + w2 / m1) / (w1 + w2));
        }
    }
    const double h0 = x[1] - x[0], h1 = x[2] - x[1];
    d[0] = pchip_end_slope(h0, h1, (y[1] - y[0]) / h0, (y[2] - y[1]) / h1);
    const double g0 = x[n - 1] - x[n - 2], g1 = x[n - 2] - x[n - 3];
    d[n - 1] = pchip_end_slope(g0, g1, (y[n - 1] - y[n - 2]) / g0, (y[n - 2] - y[n - 3]) / g1);
}

/* The cubic Hermite interpolant of (x, y, d) at v, x[0] <= v <= x[n - 1]:
 * on the piece [x_k, x_k+1] of length h, with t = (v - x_k) / h and u = 1 - t,
 *   y = u^2 [(1 + 2t) y_k + t h d_k] + t^2 [(3 - 2t) y_k+1 - u h d_k+1] */
static double pchip_eval(const double *x, const double *y, const double *d, int n, double v)
{
    const int lo = grid_interval(x, n, v), hi = lo + 1;
    const double h = x[hi] - x[lo], t = (v - x[lo]) / h, u = 1.0 - t;
    return u * u * ((1.0 + 2.0 * t) * y[lo] + t * h * d[lo]) +
           t * t * ((3.0 - 2.0 * t) * y[hi] - u * h * d[hi]);
}

/* y of the curve at the slip s >= 0: the interpolant on the points, the last
 * point's value beyond them */
static double curve_at(const motor_curve *c, const double *y, const double *d, double s)
{
    if (s >= c->s[c->n - 1])
        return y[c->n - 1];
    return pchip_eval(c->s, y, d, c->n, s);
}

/* The torque [N m] at the slip s: odd in s (above synchronous speed the motor
 * brakes as a generator, as on the Kloss curve), held at the last point's beyond it. */
double motor_curve_torque(const motor_curve *c, double s)
{
    return s >= 0.0 ? curve_at(c, c->T, c->dT, s) : -curve_at(c, c->T, c->dT, -s);
}

/* The line current [A] at the slip s (the curve has currents): even in s. */
double motor_curve_current(const motor_curve *c, double s)
{
    return curve_at(c, c->I, c->dI, fabs(s));
}

void motor_curve_free(motor_curve *c)
{
    free(c->s); /* one block holds every array */
    memset(c, 0, sizeof *c);
}

/* Check the n points of a curve (slips s, torques T [N m], currents I [A] or NULL)
 * and set c up with copies of them, the point (0, 0) first if the slips begin
 * above 0, and the interpolants' slopes.  Returns 0; 1 with the reason in why
 * ("point k, slip|torque|current: ...", k counting from 1 over the points given,
 * or a reason about the whole curve); 2 out of memory. */
int motor_curve_set(motor_curve *c, int n, const double *s, const double *T, const double *I,
                    char *why, int size)
{
    const size_t sz = (size_t)size;
    memset(c, 0, sizeof *c);
    if (n < 2) {
        snprintf(why, sz,
                 "needs at least 2 points, from synchronous speed (s = 0) to standstill (s = 1) "
                 "(got %d)",
                 n);
        return 1;
    }
    for (int k = 0; k < n; k++) {
        if (!isfinite(s[k])) {
            snprintf(why, sz, "point %d, slip: must be a finite number (got %g)", k + 1, s[k]);
            return 1;
        }
        if (!isfinite(T[k]) || fabs(T[k]) > CST_PLAUSIBLE_MAX) {
            snprintf(why, sz, "point %d, torque: must be a finite number of at most %g N*m (got %g)",
                     k + 1, CST_PLAUSIBLE_MAX, T[k]);
            return 1;
        }
        if (I && !(I[k] > 0.0 && I[k] <= CST_PLAUSIBLE_MAX)) {
            snprintf(why, sz, "point %d, current: must be > 0 A and at most %g A (got %g)", k + 1,
                     CST_PLAUSIBLE_MAX, I[k]);
            return 1;
        }
        if (k > 0 && !(s[k] > s[k - 1])) {
            snprintf(why, sz,
                     "point %d, slip: the slips must increase strictly from point to point (%g "
                     "after %g)",
                     k + 1, s[k], s[k - 1]);
            return 1;
        }
    }
    if (s[0] < 0.0) {
        snprintf(why, sz,
                 "point 1, slip: must be >= 0 (got %g): the curve runs from synchronous speed "
                 "(s = 0) to standstill (s = 1); above synchronous speed it is taken as odd, "
                 "the motor a generator",
                 s[0]);
        return 1;
    }
    if (s[n - 1] < 1.0 || s[n - 1] > CURVE_MAX_SLIP) {
        snprintf(why, sz,
                 "point %d, slip: the curve must reach standstill (s = 1, speed 0) and end by s "
                 "= %g (the motor turned backwards at synchronous speed); it ends at s = %g",
                 n, CURVE_MAX_SLIP, s[n - 1]);
        return 1;
    }
    if (s[0] == 0.0 && T[0] != 0.0) {
        snprintf(why, sz, "point 1, torque: must be 0 at synchronous speed (s = 0; got %g N*m)",
                 T[0]);
        return 1;
    }
    if (s[0] > 0.0 && I) {
        snprintf(why, sz,
                 "point 1, slip: a curve with currents must begin at synchronous speed (s = 0) "
                 "with the no-load current (it begins at s = %g)",
                 s[0]);
        return 1;
    }
    int k_b = 0;
    for (int k = 0; k < n; k++) {
        if (s[k] > 0.0 && !(T[k] > 0.0)) {
            snprintf(why, sz,
                     "point %d, torque: must be > 0 below synchronous speed (got %g N*m at s = "
                     "%g)",
                     k + 1, T[k], s[k]);
            return 1;
        }
        if (T[k] > T[k_b])
            k_b = k;
    }
    for (int k = 1; k <= k_b; k++)
        if (!(T[k] > T[k - 1])) {
            snprintf(why, sz,
                     "point %d, torque: must rise from synchronous speed up to the largest "
                     "torque, the breakdown torque (%g N*m at s = %g), but falls to %g N*m at s "
                     "= %g",
                     k + 1, T[k_b], s[k_b], T[k], s[k]);
            return 1;
        }
    const int add = s[0] > 0.0; /* the point (0, 0) first */
    const int m = n + add;
    double *block = malloc((size_t)m * (I ? 5u : 3u) * sizeof(double));
    if (!block) {
        snprintf(why, sz, "out of memory");
        return 2;
    }
    c->n = m;
    c->s = block;
    c->T = block + m;
    c->dT = block + 2 * m;
    c->s[0] = c->T[0] = 0.0;
    memcpy(c->s + add, s, (size_t)n * sizeof(double));
    memcpy(c->T + add, T, (size_t)n * sizeof(double));
    pchip_slopes(c->s, c->T, c->dT, m);
    if (I) {
        c->I = block + 3 * m;
        c->dI = block + 4 * m;
        memcpy(c->I, I, (size_t)n * sizeof(double));
        pchip_slopes(c->s, c->I, c->dI, m);
    }
    c->k_b = k_b + add;
    return 0;
}

/* ---- the induction motor's setup -------------------------------------------------- */

/* The curve given as points: its breakdown point is its largest torque, the rated
 * torque its torque at the rated slip, which must lie on the stable branch. */
/* The steepest curve at synchronous speed, in T_n / s_n, that a run takes (kloss_setup
 * says why; a table's is held to the same) */
#define MAX_STEEPNESS 20.0

static int curve_setup(induction_motor *im, const motor_curve *c, double s_n, char *why,
                       int size)
{
    im->curve = c;
    im->T_b = c->T[c->k_b];
    im->s_b = c->s[c->k_b];
    im->eps = NAN;
    if (!(s_n < im->s_b)) {
        snprintf(why, (size_t)size,
                 "motor.speed\tmust lie on motor.curve's stable branch, between synchronous "
                 "speed and the speed of the breakdown torque (rated slip %g, breakdown slip "
                 "%g)",
                 s_n, im->s_b);
        return 1;
    }
    im->T_rated = motor_curve_torque(c, s_n);
    /* the curve's slope at synchronous speed, as on the Kloss curve below */
    const double steep = c->dT[0] * s_n / im->T_rated;
    if (steep > MAX_STEEPNESS) {
        snprintf(why, (size_t)size,
                 "motor.curve\tis flat at the rated point: its slope at synchronous speed is "
                 "%.3g times T_n / s_n (T_n = %.6g N*m, its torque at motor.speed), at most 20; "
                 "a motor's curve runs nearly straight up to its rated point",
                 steep, im->T_rated);
        return 1;
    }
    return 0;
}

/* The Kloss curve through the rated point s_n and the datasheet's torque ratios. */
static int kloss_setup(induction_motor *im, const induction_data *d, double s_n, char *why,
                       int size)
{
    const double lambda = d->breakdown_ratio, mu = d->locked_rotor_ratio;
    if (!(lambda > 1.0)) {
        snprintf(why, (size_t)size,
                 "motor.breakdown_torque_ratio\tmust be > 1: the breakdown torque is the curve's "
                 "largest (got %g)",
                 lambda);
        return 1;
    }
    im->T_rated = d->P_rated / d->w_rated;
    im->T_b = lambda * im->T_rated;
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
    if (steep > MAX_STEEPNESS) {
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
    return 0;
}

/* Set up the motor from the nameplate and datasheet: synchronous and rated
 * speeds [rad/s], rated power [W], breakdown and locked-rotor torques over the
 * rated torque (the latter NaN: the simple Kloss curve), or the curve as points
 * instead; rated current [A], locked-rotor and no-load currents over it (NaN
 * rated current: no current unless the curve's points have it).  Returns 0, or 1
 * with the reason in why (the parameter it concerns first). */
int induction_setup(induction_motor *im, const induction_data *d, char *why, int size)
{
    memset(im, 0, sizeof *im);
    im->w_sync = d->w_sync;
    im->start = d->start_time;
    const double s_n = (d->w_sync - d->w_rated) / d->w_sync;
    if (!(s_n > 0.0 && s_n < 1.0)) {
        snprintf(why, (size_t)size,
                 "motor.synchronous_speed\tmust be above motor.speed, the rated speed (got %g and "
                 "%g rad/s)",
                 d->w_sync, d->w_rated);
        return 1;
    }
    im->s_n = s_n;
    if (d->curve ? curve_setup(im, d->curve, s_n, why, size) : kloss_setup(im, d, s_n, why, size))
        return 1;
    /* current: I^2 = I_0^2 + K^2 s^2 / (s^2 + s_i^2), the rotor branch of the
     * equivalent circuit with the magnetising current in quadrature, through
     * the no-load (s = 0), rated (s_n) and locked-rotor (s = 1) currents */
    im->I0_sq = -1.0;
    if (isfinite(d->I_rated) && !(d->curve && d->curve->I)) {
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

/* The induction motor's data among the parameter values p (indexed by CST_P_*), with
 * the curve as points if motor.curve = table and one is given. */
induction_data induction_data_from(const double *p, const motor_curve *curve)
{
    const int table = (int)p[CST_P_MOTOR_CURVE] == CST_MOTOR_CURVE_TABLE && curve->n > 0;
    return (induction_data){p[CST_P_MOTOR_SYNCHRONOUS_SPEED],
                            p[CST_P_MOTOR_SPEED],
                            p[CST_P_MOTOR_RATED_POWER],
                            p[CST_P_MOTOR_BREAKDOWN_RATIO],
                            p[CST_P_MOTOR_LOCKED_ROTOR_RATIO],
                            p[CST_P_MOTOR_RATED_CURRENT],
                            p[CST_P_MOTOR_LOCKED_ROTOR_CURRENT],
                            p[CST_P_MOTOR_NO_LOAD_CURRENT],
                            p[CST_P_MOTOR_START_TIME],
                            table ? curve : NULL};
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

/* torque [N m] at the slip s, on the curve given as points or on Kloss's */
static double torque_at_slip(const induction_motor *im, double s)
{
    if (im->curve)
        return motor_curve_torque(im->curve, s);
    return im->T_b * kloss(s, im->s_b, im->eps);
}

/* torque at the motor shaft [N m], motoring positive */
double induction_torque(const induction_motor *im, double w)
{
    return torque_at_slip(im, induction_slip(im, w));
}

/* whether the motor has a current estimate: the curve's points, or (M4) */
int induction_has_current(const induction_motor *im)
{
    return (im->curve && im->curve->I) || im->I0_sq >= 0.0;
}

/* current [A] from the curve (0 without current data) */
double induction_current(const induction_motor *im, double w)
{
    if (im->curve && im->curve->I)
        return motor_curve_current(im->curve, induction_slip(im, w));
    if (im->I0_sq < 0.0)
        return 0.0;
    const double s = induction_slip(im, w), s2 = s * s;
    return sqrt(im->I0_sq + im->K_sq * s2 / (s2 + im->si_sq));
}

/* The speed [rad/s] at which the motor gives torque T on the curve's stable
 * branch (|s| < s_b, where the torque rises with the slip: on a curve given as
 * points from s = 0 to its largest torque), or NaN if |T| exceeds the breakdown
 * torque. */
double induction_speed_for_torque(const induction_motor *im, double T)
{
    if (!(fabs(T) < im->T_b))
        return NAN;
    double lo = -im->s_b, hi = im->s_b; /* the torque rises with s on it */
    for (int i = 0; i < 200 && hi - lo > 1e-16; i++) {
        const double mid = 0.5 * (lo + hi);
        if (torque_at_slip(im, mid) < T)
            lo = mid;
        else
            hi = mid;
    }
    return im->w_sync * (1.0 - 0.5 * (lo + hi));
}

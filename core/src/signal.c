/*
 * Piecewise-linear (or piecewise-constant) time tables.  Every table time is
 * a breakpoint at which the integrator stops, so within one step the signal
 * is a single linear piece; which piece is chosen by the anchor time (the
 * start of the step), so a jump is seen on its left by the step that ends on
 * it and on its right by the step that starts from it.
 */
#include "internal.h"

/* index of the piece holding the anchor: last i with t[i] <= anchor */
static int piece(const cst_signal *s, double anchor)
{
    int lo = 0, hi = s->n - 1;
    if (anchor < s->t[0])
        return -1;
    while (lo < hi) {
        const int mid = (lo + hi + 1) / 2;
        if (s->t[mid] <= anchor)
            lo = mid;
        else
            hi = mid - 1;
    }
    return lo;
}

double signal_eval(const cst_signal *s, double t, double anchor)
{
    const int i = piece(s, anchor);
    if (i < 0)
        return s->v[0];
    if (i >= s->n - 1 || s->interp == CST_INTERP_PREVIOUS)
        return s->v[i];
    const double dt = s->t[i + 1] - s->t[i];
    if (!(dt > 0.0))
        return s->v[i + 1];
    return s->v[i] + (s->v[i + 1] - s->v[i]) * (t - s->t[i]) / dt;
}

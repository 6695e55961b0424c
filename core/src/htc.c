/*
 * Heat transfer coefficient data: the table HTC(F_app, |omega_slip|) of
 * Eq. 4.11 with its grid cells, and the history buffer behind its transport
 * delay (Eq. 4.12).  How they enter the disc's heat balance is thermal.c.
 */
#include "internal.h"

/* Grid cell of v along an axis x[0..n-1]: -1 below x[0], n-1 above x[n-1],
 * else i with x[i] <= v < x[i+1]. */
int htc_cell(const double *x, int n, double v)
{
    if (n == 1)
        return 0;
    if (v < x[0])
        return -1;
    if (v >= x[n - 1])
        return n - 1;
    return grid_interval(x, n, v);
}

/* Distance of v to the edges of its cell, >= 0 while v stays inside. */
double htc_cell_margin(const double *x, int n, int cell, double v)
{
    if (n == 1)
        return 1.0;
    if (cell < 0)
        return x[0] - v;
    if (cell >= n - 1)
        return v - x[n - 1];
    const double below = v - x[cell], above = x[cell + 1] - v;
    if (cell == 0 && x[0] <= 0.0)
        return above; /* lookups are >= 0: an edge at or below zero is never crossed */
    return below < above ? below : above;
}

/* The cell lies at or beyond the axis's last value, where the table holds
 * its edge values (an axis of one value has no edge). */
int htc_cell_at_edge(int n, int cell)
{
    return n > 1 && cell == n - 1;
}

/* position and weight of v inside cell: a clamped side is constant, an inner
 * cell is linear (and extends smoothly past its edges until the located event
 * moves the lookup to the next cell) */
static int corner(const double *x, int n, int cell, double v, double *w)
{
    if (n == 1 || cell < 0) {
        *w = 0.0;
        return 0;
    }
    if (cell >= n - 1) {
        *w = 1.0;
        return n - 2;
    }
    *w = (v - x[cell]) / (x[cell + 1] - x[cell]);
    return cell;
}

/* Bilinear interpolation inside cell (cf, cn), clamped beyond the grid. */
double htc_table_eval_cell(const htc_table *tab, int cf, int cn, double force, double speed)
{
    double wf, wn;
    const int i = corner(tab->force, tab->nf, cf, force, &wf);
    const int j = corner(tab->speed, tab->nn, cn, speed, &wn);
    const int nn = tab->nn;
    const int i1 = tab->nf > 1 ? i + 1 : i, j1 = nn > 1 ? j + 1 : j;
    const double v00 = tab->values[i * nn + j], v01 = tab->values[i * nn + j1];
    const double v10 = tab->values[i1 * nn + j], v11 = tab->values[i1 * nn + j1];
    return (1.0 - wf) * ((1.0 - wn) * v00 + wn * v01) + wf * ((1.0 - wn) * v10 + wn * v11);
}

/* ---- history ring buffer ------------------------------------------------ */

/* position of the i-th oldest sample in the ring (i < cap) */
static inline int slot(const htc_history *h, int i)
{
    const int k = h->start + i;
    return k < h->cap ? k : k - h->cap;
}
#define HT(h, i) ((h)->t[slot((h), (i))])
#define HV(h, i) ((h)->v[slot((h), (i))])

void history_reset(htc_history *h, double min_spacing)
{
    h->start = 0;
    h->count = 0;
    h->min_spacing = min_spacing;
    if (h->hunt)
        *h->hunt = 0;
}

int history_wants(const htc_history *h, double t, int force)
{
    return force || h->count == 0 || t - HT(h, h->count - 1) >= h->min_spacing;
}

int history_append(htc_history *h, double t, double v, double oldest_needed, int force)
{
    if (!history_wants(h, t, force))
        return 0;
    /* drop samples no query can reach any more, keeping one before the
     * oldest time still needed so that it can be interpolated */
    while (h->count > 2 && HT(h, 1) <= oldest_needed) {
        h->start = (h->start + 1) % h->cap;
        h->count--;
        if (h->hunt && *h->hunt > 0)
            (*h->hunt)--; /* the same sample, one place nearer the oldest */
    }
    if (h->count == h->cap)
        return -1;
    const int k = (h->start + h->count) % h->cap;
    h->t[k] = t;
    h->v[k] = v;
    h->count++;
    return 0;
}

/* Whether sample i lies before t: at or before it (+tol) for the right-hand
 * value, strictly before it (-tol) for the left-hand value.  The samples are
 * in time order, so this holds up to some sample and not after it. */
static inline int before(const htc_history *h, int i, double t, double tol, int right)
{
    const double ti = HT(h, i);
    return right ? (ti <= t + tol) : (ti < t - tol);
}

/* The last sample before t (see before), or 0 if none.  Found from the last
 * search's sample: steps of 1, 2, 4, ... away from it until they bracket the
 * answer, then bisection inside the bracket.  The queries of a step lie a few
 * samples apart, where a bisection of the whole history costs log2(count)
 * probes every time; as "before" holds on a prefix of the samples, both find
 * the same one. */
static int last_before(const htc_history *h, double t, double tol, int right)
{
    const int n = h->count;
    int g = h->hunt ? *h->hunt : 0;
    g = g < 0 ? 0 : (g > n - 1 ? n - 1 : g);
    int lo, hi; /* the answer is in [lo, hi], lo before t unless lo = 0 */
    if (before(h, g, t, tol, right)) {
        int step = 1;
        lo = g;
        while (lo + step <= n - 1 && before(h, lo + step, t, tol, right)) {
            lo += step;
            step *= 2;
        }
        hi = lo + step <= n - 1 ? lo + step - 1 : n - 1;
    } else {
        int step = 1, after = g; /* the first sample known not before t */
        lo = 0;
        while (after - step >= 0) {
            if (before(h, after - step, t, tol, right)) {
                lo = after - step;
                break;
            }
            after -= step;
            step *= 2;
        }
        hi = after - 1;
    }
    while (lo < hi) {
        const int mid = (lo + hi + 1) / 2;
        if (before(h, mid, t, tol, right))
            lo = mid;
        else
            hi = mid - 1;
    }
    if (h->hunt)
        *h->hunt = lo;
    return lo;
}

double history_eval(const htc_history *h, double t, int right)
{
    const int n = h->count;
    if (n == 0)
        return NAN;
    if (t <= HT(h, 0))
        return HV(h, 0);
    if (t >= HT(h, n - 1))
        return HV(h, n - 1);
    /* tolerance against rounding of the delayed breakpoint times */
    const double tol = 1e-9 * (1.0 + fabs(t));
    /* the last sample with t_i <= t (+tol) for the right-hand value, or
     * t_i < t (-tol) for the left-hand value */
    const int lo = last_before(h, t, tol, right);
    if (lo >= n - 1)
        return HV(h, n - 1);
    const double t0 = HT(h, lo), t1 = HT(h, lo + 1);
    const double v0 = HV(h, lo), v1 = HV(h, lo + 1);
    if (!(t1 > t0))
        return right ? v1 : v0;
    double w = (t - t0) / (t1 - t0);
    w = w < 0.0 ? 0.0 : (w > 1.0 ? 1.0 : w);
    return v0 + w * (v1 - v0);
}

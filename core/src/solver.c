/*
 * Adaptive Rosenbrock integrator for small stiff systems.
 *
 * Method: Rodas4 of Hairer & Wanner (Solving Ordinary Differential Equations
 * II, 2nd ed., Sec. VI.4), 6 stages, order 4 with an embedded order-3
 * estimate, L-stable and stiffly accurate, with its order-3 continuous
 * extension.  Written in the transformed form that needs one LU of
 *     W = I / (h gamma) - J
 * per step and no Newton iteration.  J is a forward-difference Jacobian
 * (columns known to be zero are skipped) and df/dt a forward difference in t.
 *
 * Around the steps: time breakpoints are stepped to exactly; state events
 * (sign changes of g_k) are located on the dense output with the Illinois
 * method and the step is cut there, so every discontinuity of the model sits
 * on a step boundary.  tests/test_solver.py checks the order of the method
 * and of its dense output.
 */
#include "internal.h"

#include <float.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* Rodas4 coefficients (transformed form, as tabulated with the method) */
static const double GAMMA = 0.25;
static const double C2 = 0.386, C3 = 0.21, C4 = 0.63;
static const double D1 = 0.25, D2 = -0.1043, D3 = 0.1035, D4 = -0.03620000000000023;
static const double A21 = 1.544;
static const double A31 = 0.9466785280815826, A32 = 0.2557011698983284;
static const double A41 = 3.314825187068521, A42 = 2.896124015972201, A43 = 0.9986419139977817;
static const double A51 = 1.221224509226641, A52 = 6.019134481288629, A53 = 12.53708332932087,
                    A54 = -0.6878860361058950;
static const double C21 = -5.6688;
static const double C31 = -2.430093356833875, C32 = -0.2063599157091915;
static const double C41 = -0.1073529058151375, C42 = -9.594562251023355,
                    C43 = -20.47028614809616;
static const double C51 = 7.496443313967647, C52 = -10.24680431464352, C53 = -33.99990352819905,
                    C54 = 11.70890893206160;
static const double C61 = 8.083246795921522, C62 = -7.981132988064893, C63 = -31.52159432874371,
                    C64 = 16.31930543123136, C65 = -6.058818238834054;
static const double H21 = 10.12623508344586, H22 = -7.487995877610167, H23 = -34.80091861555747,
                    H24 = -7.992771707568823, H25 = 1.025137723295662;
static const double H31 = -0.6762803392801253, H32 = 6.087714651680015, H33 = 16.43084320892478,
                    H34 = 24.76722511418386, H35 = -6.594389125716872;

static double now_seconds(void)
{
    struct timespec ts;
    timespec_get(&ts, TIME_UTC);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* ---- linear algebra -------------------------------------------------- */

int lu_factor(int n, double *a, int *piv)
{
    for (int k = 0; k < n; k++) {
        int p = k;
        double best = fabs(a[k * n + k]);
        for (int i = k + 1; i < n; i++) {
            const double v = fabs(a[i * n + k]);
            if (v > best) {
                best = v;
                p = i;
            }
        }
        piv[k] = p;
        if (!(best > 0.0))
            return -1;
        if (p != k) {
            for (int j = 0; j < n; j++) {
                const double tmp = a[k * n + j];
                a[k * n + j] = a[p * n + j];
                a[p * n + j] = tmp;
            }
        }
        const double inv = 1.0 / a[k * n + k];
        for (int i = k + 1; i < n; i++) {
            const double l = a[i * n + k] * inv;
            if (l == 0.0)
                continue;
            a[i * n + k] = l;
            for (int j = k + 1; j < n; j++)
                a[i * n + j] -= l * a[k * n + j];
        }
    }
    return 0;
}

/* The banded LU's factorisation and solve are inlined with constant bandwidths for
 * the belt's band (cst_belt.h), whose loops the compiler then unrolls: the same
 * operations in the same order. */
#if defined(__clang__)
#define ALWAYS_INLINE inline __attribute__((always_inline))
#define UNROLL _Pragma("unroll")
#elif defined(__GNUC__)
#define ALWAYS_INLINE inline __attribute__((always_inline))
#define UNROLL _Pragma("GCC unroll 16")
#else
#define ALWAYS_INLINE inline
#define UNROLL
#endif

/* lu_factor swaps whole rows, so all swaps are applied to b before the forward
 * substitution (as LAPACK's getrs does). */
static ALWAYS_INLINE void apply_pivots(int n, const int *piv, double *b)
{
    for (int k = 0; k < n; k++) {
        const int p = piv[k];
        if (p != k) {
            const double tmp = b[k];
            b[k] = b[p];
            b[p] = tmp;
        }
    }
}

void lu_solve(int n, const double *lu, const int *piv, double *b)
{
    apply_pivots(n, piv, b);
    for (int k = 0; k < n; k++)
        for (int i = k + 1; i < n; i++)
            b[i] -= lu[i * n + k] * b[k];
    for (int i = n - 1; i >= 0; i--) {
        double s = b[i];
        for (int j = i + 1; j < n; j++)
            s -= lu[i * n + j] * b[j];
        b[i] = s / lu[i * n + i];
    }
}


/* b[q] -= l[q] c for q = 1 .. count: a column's elimination in the solve, a row's
 * in the factorisation. */
static ALWAYS_INLINE void eliminate(double *b, const double *l, double c, const int count)
{
    UNROLL
    for (int q = 1; q <= count; q++)
        b[q] -= l[q] * c;
}

/* Banded LU with partial pivoting (the row interchanges of LINPACK's dgbfa):
 * the pivot of column k is sought in rows k .. k + ml, the interchange reaches
 * columns up to k + ml + mu, and the multipliers stay in the rows they were
 * computed in, so that the solve interleaves interchanges and elimination. */
static ALWAYS_INLINE int band_factor_body(int n, const int ml, const int mu, double *a, int *piv)
{
    const int wd = 2 * ml + mu + 1;
#define AB(i, j) a[(size_t)(i) * (size_t)wd + (size_t)((j) - (i) + ml)]
    for (int k = 0; k < n; k++) {
        const int imax = k + ml < n - 1 ? k + ml : n - 1;
        const int jmax = k + ml + mu < n - 1 ? k + ml + mu : n - 1;
        int p = k;
        double best = fabs(AB(k, k));
        for (int i = k + 1; i <= imax; i++) {
            const double v = fabs(AB(i, k));
            if (v > best) {
                best = v;
                p = i;
            }
        }
        piv[k] = p;
        if (!(best > 0.0))
            return -1;
        if (p != k) {
            for (int j = k; j <= jmax; j++) {
                const double tmp = AB(k, j);
                AB(k, j) = AB(p, j);
                AB(p, j) = tmp;
            }
        }
        const double inv = 1.0 / AB(k, k);
        for (int i = k + 1; i <= imax; i++) {
            const double l = AB(i, k) * inv;
            AB(i, k) = l;
            if (l == 0.0)
                continue;
            /* row i's (i, k + q) -= l (k, k + q), q = 1 .. jmax - k */
            if (jmax == k + ml + mu)
                eliminate(&AB(i, k), &AB(k, k), l, ml + mu);
            else
                eliminate(&AB(i, k), &AB(k, k), l, jmax - k);
        }
    }
    return 0;
#undef AB
}

int band_lu_factor(int n, int ml, int mu, double *a, int *piv)
{
    if (ml == BELT_BAND_LOWER && mu == BELT_BAND_UPPER)
        return band_factor_body(n, BELT_BAND_LOWER, BELT_BAND_UPPER, a, piv);
    return band_factor_body(n, ml, mu, a, piv);
}

/* One row of the back substitution, u[q] the row's entry (i, i + q) and x = b + i:
 * the terms of x[2 ..] first, in two partial sums, and that of x[1], solved just
 * before, last: from one row to the next the chain is one multiply-add and the
 * division (30 -> 18 us for n = 800, ml = mu = 5). */
static ALWAYS_INLINE double back_row(const double *u, const double *x, const int len)
{
    double s0 = 0.0, s1 = 0.0;
    int q = 2;
    UNROLL
    for (; q + 1 <= len; q += 2) {
        s0 += u[q] * x[q];
        s1 += u[q + 1] * x[q + 1];
    }
    if (q <= len)
        s0 += u[q] * x[q];
    const double rest = x[0] - (s0 + s1);
    return (len >= 1 ? rest - u[1] * x[1] : rest) / u[0];
}

/* band_lu_solve's body (see band_factor_body) */
static ALWAYS_INLINE void band_solve_body(int n, const int ml, const int mu, const double *a,
                                          const double *lm, const int *piv, double *b)
{
    const int wd = 2 * ml + mu + 1;
    for (int k = 0; k < n; k++) {
        const int p = piv[k]; /* the interchange, done even when p = k (no branch) */
        const double bk = b[p];
        b[p] = b[k];
        b[k] = bk;
        /* the multipliers of column k, (i, k), side by side in lm[k ml + i - k - 1] */
        const double *l = lm + (size_t)k * (size_t)ml - 1;
        if (k + ml < n)
            eliminate(b + k, l, bk, ml);
        else
            eliminate(b + k, l, bk, n - 1 - k);
    }
    for (int i = n - 1; i >= 0; i--) {
        const double *u = a + (size_t)i * (size_t)wd + (size_t)ml; /* (i, i + q) at u[q] */
        b[i] = i + ml + mu < n - 1 ? back_row(u, b + i, ml + mu) : back_row(u, b + i, n - 1 - i);
    }
}

void band_lu_solve(int n, int ml, int mu, const double *a, const double *lm, const int *piv,
                   double *b)
{
    if (ml == BELT_BAND_LOWER && mu == BELT_BAND_UPPER)
        band_solve_body(n, BELT_BAND_LOWER, BELT_BAND_UPPER, a, lm, piv, b);
    else
        band_solve_body(n, ml, mu, a, lm, piv, b);
}

/* The dense LU over its nonzeros (cst_solver.h). */
int lu_nonzeros(int n, const double *lu, int *nz, int *l, int *u)
{
    int c = 0;
    for (int k = 0; k < n; k++) {
        l[k] = c;
        for (int i = k + 1; i < n; i++)
            if (lu[i * n + k] != 0.0)
                nz[c++] = i;
    }
    l[n] = c;
    for (int i = 0; i < n; i++) {
        u[i] = c;
        for (int j = i + 1; j < n; j++)
            if (lu[i * n + j] != 0.0)
                nz[c++] = j;
    }
    u[n] = c;
    return c;
}

/* lu_solve's terms in its order, less those of an entry that is 0 (or -0).  Such a
 * term is +-0, and leaving it out changes a sum only where the sum is zero, and
 * then only its sign.  Inlined into the stages' solve (solve_scaled). */
static ALWAYS_INLINE void solve_nonzeros_body(int n, const double *lu, const int *piv,
                                              const int *nz, const int *l, const int *u,
                                              double *b)
{
    apply_pivots(n, piv, b);
    for (int k = 0; k < n; k++)
        for (int q = l[k]; q < l[k + 1]; q++)
            b[nz[q]] -= lu[nz[q] * n + k] * b[k];
    for (int i = n - 1; i >= 0; i--) {
        double s = b[i];
        for (int q = u[i]; q < u[i + 1]; q++)
            s -= lu[i * n + nz[q]] * b[nz[q]];
        b[i] = s / lu[i * n + i];
    }
}

void lu_solve_nonzeros(int n, const double *lu, const int *piv, const int *nz, const int *l,
                       const int *u, double *b)
{
    solve_nonzeros_body(n, lu, piv, nz, l, u, b);
}

/* ---- workspace -------------------------------------------------------- */

static ros_work *create(int n, int n_events, int nb, int kc, int ml, int mu)
{
    ros_work *w = calloc(1, sizeof *w);
    if (!w)
        return NULL;
    w->n = n;
    w->max_steps = CST_STEP_BUDGET_DEFAULT;
    const size_t nv = ml < 0 ? 16 : 18; /* vectors of length n */
    const size_t ne = n_events > 0 ? (size_t)n_events : 1;
    /* the Jacobian and the iteration matrix: dense n x n, or a bordered band */
    const size_t nj = ml < 0 ? (size_t)n * (size_t)n : 0;
    w->ml = ml;
    w->mu = mu;
    w->nb = nb;
    w->kc = kc;
    if (ml >= 0) {
        const size_t m = (size_t)(n - nb), b = (size_t)nb, c = (size_t)kc;
        w->bj = calloc(m * (size_t)(ml + mu + 1) + b * b + 2 * b * c + 1, sizeof(double));
        w->bl = calloc(m * (size_t)(3 * ml + mu + 1) + b * b + b * c + m * b + 1, sizeof(double));
        w->piv_s = calloc(b + 1, sizeof(int));
        w->znz = calloc(b + 1, sizeof(int));
        w->reach = malloc((b + 1) * sizeof(int));
        w->jq = calloc((size_t)ROS_QUAD_ROWS * (size_t)n + 1, sizeof(double));
        if (!w->bj || !w->bl || !w->piv_s || !w->znz || !w->reach || !w->jq) {
            ros_destroy(w);
            return NULL;
        }
        w->G = w->bj + m * (size_t)(ml + mu + 1);
        w->E = w->G + b * b;
        w->F = w->E + b * c;
        w->S = w->bl + m * (size_t)(2 * ml + mu + 1);
        w->Es = w->S + b * b;
        w->Z = w->Es + b * c;
        w->lm = w->Z + m * b;
        for (size_t j = 0; j < b; j++)
            w->reach[j] = 1;
    }
    w->y = calloc((size_t)n * nv + 3 * ne + 2 * nj, sizeof(double));
    w->jac_skip = calloc((size_t)n + 1, sizeof(int));
    w->piv = calloc((size_t)n + 1, sizeof(int));
    if (ml < 0) /* L's and U's strict parts and the quadratures' rows: n^2 at most */
        w->nz = calloc(nj + 3 * ((size_t)n + 1), sizeof(int));
    if (!w->y || !w->jac_skip || !w->piv || (ml < 0 && !w->nz)) {
        ros_destroy(w);
        return NULL;
    }
    if (ml < 0) {
        w->nz_l = w->nz + nj;
        w->nz_u = w->nz_l + n + 1;
        w->nz_q = w->nz_u + n + 1;
    }
    double *p = w->y + n;
    w->scale = p, p += n;
    w->f0 = p, p += n;
    w->ft = p, p += n;
    w->ys = p, p += n;
    w->fs = p, p += n;
    w->ynew = p, p += n;
    for (int i = 0; i < 6; i++)
        w->k[i] = p, p += n;
    w->dense[0] = p, p += n;
    w->dense[1] = p, p += n;
    w->yold = p, p += n;
    if (ml >= 0) {
        w->yq = p, p += n;
        w->fq = p, p += n;
    }
    w->g0 = p, p += ne;
    w->g1 = p, p += ne;
    w->gtmp = p, p += ne;
    w->jac = p, p += nj;
    w->lu = p;
    w->rtol = 1e-6;
    w->h = 0.0;
    return w;
}

ros_work *ros_create(int n, int n_events)
{
    return create(n, n_events, 0, 0, -1, -1);
}

ros_work *ros_create_banded(int n, int n_events, int nb, int kc, int ml, int mu)
{
    if (nb < 0 || kc < 0 || ml < 0 || mu < 0 || kc > ml + mu + 1 || nb >= n)
        return NULL;
    return create(n, n_events, nb, kc, ml, mu);
}

void ros_destroy(ros_work *w)
{
    if (!w)
        return;
    free(w->y);
    free(w->jac_skip);
    free(w->piv);
    free(w->nz);
    free(w->bj);
    free(w->bl);
    free(w->piv_s);
    free(w->znz);
    free(w->reach);
    free(w->jq);
    free(w);
}

void ros_start(ros_work *w, double t, const double *y)
{
    /* states whose Jacobian columns are all zero (quadratures) must come last */
    w->n_dyn = w->n;
    while (w->n_dyn > 0 && w->jac_skip[w->n_dyn - 1])
        w->n_dyn--;
    w->t = t;
    memcpy(w->y, y, (size_t)w->n * sizeof(double));
    w->t_step0 = t;
    w->h_step = 0.0;
    w->zeno_t0 = -INFINITY;
    w->zeno_count = 0;
    memcpy(w->yold, y, (size_t)w->n * sizeof(double));
    memcpy(w->ynew, y, (size_t)w->n * sizeof(double));
    memset(w->dense[0], 0, (size_t)w->n * sizeof(double));
    memset(w->dense[1], 0, (size_t)w->n * sizeof(double));
}

/* State i of the continuous extension at th = (t - t_step0) / h_step, th1 = 1 - th. */
static inline double dense_at(const ros_work *w, double th, double th1, int i)
{
    return th1 * w->yold[i] + th * (w->ynew[i] + th1 * (w->dense[0][i] + th * w->dense[1][i]));
}

void ros_dense_leading(const ros_work *w, double t, int k, double *y)
{
    if (!(w->h_step > 0.0)) {
        memcpy(y, w->ynew, (size_t)k * sizeof(double));
        return;
    }
    const double th = (t - w->t_step0) / w->h_step, th1 = 1.0 - th;
    for (int i = 0; i < k; i++)
        y[i] = dense_at(w, th, th1, i);
}

void ros_dense(const ros_work *w, double t, double *y)
{
    ros_dense_leading(w, t, w->n, y);
}

double ros_dense_one(const ros_work *w, double t, int i)
{
    if (!(w->h_step > 0.0))
        return w->ynew[i];
    const double th = (t - w->t_step0) / w->h_step, th1 = 1.0 - th;
    return dense_at(w, th, th1, i);
}

/* ---- one step ----------------------------------------------------------- */

static int fail(ros_work *w, int code, const char *msg)
{
    if (w->err && w->err_size > 0)
        snprintf(w->err, (size_t)w->err_size, "%s", msg);
    return code;
}

static int eval(ros_work *w, const ros_callbacks *cb, double t, const double *y, double *f)
{
    w->stats.rhs_evals++;
    return cb->rhs(cb->ctx, t, y, f);
}

/* The increment of state j for its difference quotient. */
static double increment(const ros_work *w, int j)
{
    const double sq = sqrt(DBL_EPSILON);
    const double d = sq * dmax(fabs(w->y[j]), 1e-3 * w->scale[j]);
    return d > 0.0 ? d : sq;
}

/* J of the leading n_dyn states as a bordered band, by forward differences
 * with coloured columns (Curtis, Powell and Reid 1974): the band's columns
 * ml + mu + 1 apart share no row of the band, and of a colour's columns at
 * most one (of the first kc) reaches the border's rows, so one evaluation
 * gives all the columns of a colour.  A border column that does not reach the
 * band (reach[j] = 0) joins a colour without such a column; the others are
 * differenced on their own. */
static void perturb(ros_work *w, int j)
{
    const double yj = w->y[j];
    w->y[j] = yj + increment(w, j);
    w->yq[j] = w->y[j] - yj; /* the increment actually represented */
    w->fq[j] = yj;
}

static void border_column(ros_work *w, int j, int band_too)
{
    const int nb = w->nb, kc = w->kc, m = w->n_dyn - nb;
    const double inv = 1.0 / w->yq[j], *f0 = w->f0, *fs = w->fs;
    for (int i = 0; i < nb; i++)
        w->G[i * nb + j] = (fs[i] - f0[i]) * inv;
    for (int i = 0; i < kc && i < m; i++)
        w->F[i * nb + j] = band_too ? (fs[nb + i] - f0[nb + i]) * inv : 0.0;
}

static int banded_jacobian(ros_work *w, const ros_callbacks *cb)
{
    const int nb = w->nb, kc = w->kc, ml = w->ml, mu = w->mu, wd = ml + mu + 1;
    const int m = w->n_dyn - nb;
    const double *f0 = w->f0, *fs = w->fs;
    memset(w->bj, 0, (size_t)m * (size_t)wd * sizeof(double));
    int next = 0; /* the next border column to difference */
    for (; next < nb; next++) {
        if (!w->reach[next])
            continue;
        perturb(w, next);
        const int rc = eval(w, cb, w->t, w->y, w->fs);
        w->y[next] = w->fq[next];
        if (rc)
            return rc;
        border_column(w, next, 1);
    }
    int spare = 0; /* border columns that do not reach the band, in order */
    while (spare < nb && w->reach[spare])
        spare++;
    const int n_colours = wd < m ? wd : m;
    for (int colour = 0; colour < n_colours || spare < nb; colour++) {
        int joined = -1;
        if (spare < nb && (colour >= kc || colour >= n_colours)) {
            joined = spare;
            perturb(w, spare);
            do
                spare++;
            while (spare < nb && w->reach[spare]);
        }
        for (int j = colour; j < m && colour < n_colours; j += wd)
            perturb(w, nb + j);
        const int rc = eval(w, cb, w->t, w->y, w->fs);
        for (int j = colour; j < m && colour < n_colours; j += wd)
            w->y[nb + j] = w->fq[nb + j];
        if (joined >= 0)
            w->y[joined] = w->fq[joined];
        if (rc)
            return rc;
        if (joined >= 0)
            border_column(w, joined, 0);
        for (int j = colour; j < m && colour < n_colours; j += wd) {
            const double inv = 1.0 / w->yq[nb + j];
            const int i0 = j - mu > 0 ? j - mu : 0, i1 = j + ml < m - 1 ? j + ml : m - 1;
            double *col = w->bj + (size_t)j + (size_t)ml; /* entry (i, j) at col[i (wd - 1)] */
            for (int i = i0; i <= i1; i++)
                col[(size_t)i * (size_t)(wd - 1)] = (fs[nb + i] - f0[nb + i]) * inv;
            if (j < kc)
                for (int i = 0; i < nb; i++)
                    w->E[i * kc + j] = (fs[i] - f0[i]) * inv;
        }
    }
    return 0;
}

/* The same with the band and its coupling from the model (band_jacobian), and
 * the border's rows differenced with the border's rates alone (rhs_border): a
 * column of the border, and each of the first kc band columns, costs the
 * drive's evaluation, not the whole belt's. */
static int analytic_banded_jacobian(ros_work *w, const ros_callbacks *cb)
{
    const int nb = w->nb, kc = w->kc, wd = w->ml + w->mu + 1, m = w->n_dyn - nb;
    memset(w->bj, 0, (size_t)m * (size_t)wd * sizeof(double));
    memset(w->F, 0, (size_t)kc * (size_t)nb * sizeof(double));
    int rc = cb->band_jacobian(cb->ctx, w->t, w->y, w->bj, w->F);
    if (rc)
        return rc;
    if (cb->quad_jacobian) {
        memset(w->jq, 0, (size_t)ROS_QUAD_ROWS * (size_t)w->n_dyn * sizeof(double));
        w->nqa = cb->quad_jacobian(cb->ctx, w->t, w->y, w->jq, w->qi);
        if (w->nqa < 0 || w->nqa > ROS_QUAD_ROWS)
            return fail(w, CST_E_SOLVER, "quadrature rows: a bad count");
        for (int q = 0; q < w->nqa; q++) { /* the stretch of each row that is not zero */
            const double *row = w->jq + (size_t)q * (size_t)w->n_dyn;
            int j0 = 0, j1 = w->n_dyn;
            while (j0 < j1 && row[j0] == 0.0)
                j0++;
            while (j1 > j0 && row[j1 - 1] == 0.0)
                j1--;
            w->q0[q] = j0;
            w->q1[q] = j1;
        }
    }
    double *f0 = w->fq, *fs = w->fs; /* the border's rates at y, and perturbed */
    if ((rc = cb->rhs_border(cb->ctx, w->t, w->y, f0)))
        return rc;
    for (int c = 0; c < nb + (kc < m ? kc : m); c++) {
        const double yj = w->y[c];
        w->y[c] = yj + increment(w, c);
        const double inv = 1.0 / (w->y[c] - yj);
        rc = cb->rhs_border(cb->ctx, w->t, w->y, fs);
        w->y[c] = yj;
        if (rc)
            return rc;
        for (int i = 0; i < nb; i++) {
            const double d = (fs[i] - f0[i]) * inv;
            if (c < nb)
                w->G[i * nb + c] = d;
            else
                w->E[i * kc + (c - nb)] = d;
        }
    }
    return 0;
}

/* f0 = f(t, y), J and df/dt at the start of a step */
static int linearize(ros_work *w, const ros_callbacks *cb)
{
    const int n = w->n;
    const double sq = sqrt(DBL_EPSILON);
    w->nqa = -1; /* no analytic quadrature rows unless quad_jacobian gives them */
    const int analytic = w->ml < 0 && cb->jacobian;
    int rc;
    if (analytic) { /* f0 and J from one evaluation */
        w->stats.rhs_evals++;
        rc = cb->jacobian(cb->ctx, w->t, w->y, w->f0, w->jac);
    } else {
        rc = eval(w, cb, w->t, w->y, w->f0);
    }
    if (rc)
        return rc;
    if (w->ml >= 0 && cb->band_jacobian && cb->rhs_border)
        rc = analytic_banded_jacobian(w, cb);
    else if (w->ml >= 0)
        rc = banded_jacobian(w, cb);
    if (rc)
        return rc;
    for (int j = 0; j < n && w->ml < 0 && !analytic; j++) {
        if (w->jac_skip[j]) {
            for (int i = 0; i < n; i++)
                w->jac[i * n + j] = 0.0;
            continue;
        }
        const double yj = w->y[j];
        double d = sq * dmax(fabs(yj), 1e-3 * w->scale[j]);
        if (!(d > 0.0))
            d = sq;
        w->y[j] = yj + d;
        d = w->y[j] - yj; /* the increment actually represented */
        rc = eval(w, cb, w->t, w->y, w->fs);
        w->y[j] = yj;
        if (rc)
            return rc;
        for (int i = 0; i < n; i++)
            w->jac[i * n + j] = (w->fs[i] - w->f0[i]) / d;
    }
    const double tp = w->t + sq * dmax(fabs(w->t), 1.0);
    const double dt = tp - w->t;
    rc = eval(w, cb, tp, w->y, w->fs);
    if (rc)
        return rc;
    for (int i = 0; i < n; i++)
        w->ft[i] = (w->fs[i] - w->f0[i]) / dt;
    w->stats.jac_evals++;
    return 0;
}

/* The nonzeros of the dense path's LU and of J's quadrature rows (nz in
 * cst_solver.h), after a factorisation. */
static void find_nonzeros(ros_work *w)
{
    const int n = w->n, nd = w->n_dyn;
    int c = lu_nonzeros(nd, w->lu, w->nz, w->nz_l, w->nz_u);
    for (int i = nd; i < n; i++) {
        w->nz_q[i - nd] = c;
        for (int j = 0; j < nd; j++)
            if (w->jac[i * n + j] != 0.0)
                w->nz[c++] = j;
    }
    w->nz_q[n - nd] = c;
}

/* k = W^-1 r.  Leading block with the equilibrated LU, k_d = D (D^-1 W_dd D)^-1
 * D^-1 r_d; then the quadrature rows, (I/(h gamma)) k_q - J_qd k_d = r_q.  Both
 * over their nonzeros alone (the stages' solves outnumber the factorisations by
 * six or more, and the model's W has few): a term left out is +-0, so a value
 * can differ only in the sign of a zero, and the states, +0 where they are zero
 * and formed from the stages by sums, come out bit for bit the same (finite
 * values; a non-finite stage fails the step either way). */
static void solve_scaled(const ros_work *w, double *r)
{
    const int n = w->n, nd = w->n_dyn;
    for (int i = 0; i < nd; i++)
        r[i] /= w->scale[i];
    solve_nonzeros_body(nd, w->lu, w->piv, w->nz, w->nz_l, w->nz_u, r);
    for (int i = 0; i < nd; i++)
        r[i] *= w->scale[i];
    for (int i = nd; i < n; i++) {
        double s = r[i];
        const double *ji = w->jac + (size_t)i * (size_t)n;
        for (int q = w->nz_q[i - nd]; q < w->nz_q[i - nd + 1]; q++)
            s += ji[w->nz[q]] * r[w->nz[q]];
        r[i] = w->hgamma * s;
    }
}

/* Bordered banded k = W^-1 r, equilibrated as solve_scaled's: with the band
 * block B, the border's Schur complement S = G - E B^-1 F and Z = B^-1 F,
 * z = B^-1 r_band, x_border = S^-1 (r_border - E z), x_band = z - Z x_border;
 * then the quadrature rows with J_qd k_d as a directional difference quotient
 * of f at the step's start. */
static int solve_banded(ros_work *w, const ros_callbacks *cb, double *r)
{
    const int n = w->n, nd = w->n_dyn, nb = w->nb, kc = w->kc, m = nd - nb;
    for (int i = 0; i < nd; i++)
        r[i] /= w->scale[i];
    double *rb = r + nb;
    band_lu_solve(m, w->ml, w->mu, w->bl, w->lm, w->piv, rb);
    if (nb > 0) {
        for (int i = 0; i < nb; i++) {
            double s = r[i];
            for (int j = 0; j < kc; j++)
                s -= w->Es[i * kc + j] * rb[j];
            r[i] = s;
        }
        lu_solve(nb, w->S, w->piv_s, r);
        for (int j = 0; j < nb; j++) {
            if (!w->znz[j] || r[j] == 0.0)
                continue;
            const double xj = r[j], *zj = w->Z + (size_t)j * (size_t)m;
            for (int i = 0; i < m; i++)
                rb[i] -= zj[i] * xj;
        }
    }
    double knorm = 0.0;
    for (int i = 0; i < nd; i++) {
        r[i] *= w->scale[i];
        knorm = dmax(knorm, fabs(r[i]) / (w->scale[i] + fabs(w->y[i])));
    }
    if (nd == n)
        return 0;
    double *jv = w->fq;
    if (knorm > 0.0) {
        const double delta = sqrt(DBL_EPSILON) / knorm;
        for (int i = 0; i < n; i++)
            w->yq[i] = i < nd ? w->y[i] + delta * r[i] : w->y[i];
        /* with quad_jacobian's rows, the others' from the border's rates alone */
        const int rc = w->nqa >= 0 ? cb->rhs_border(cb->ctx, w->t, w->yq, jv)
                                   : eval(w, cb, w->t, w->yq, jv);
        if (rc)
            return rc;
        for (int i = nd; i < n; i++)
            jv[i] = (jv[i] - w->f0[i]) / delta;
        for (int q = 0; q < w->nqa; q++) {
            const double *row = w->jq + (size_t)q * (size_t)nd;
            double s = 0.0;
            for (int j = w->q0[q]; j < w->q1[q]; j++)
                s += row[j] * r[j];
            jv[w->qi[q]] = s;
        }
    } else {
        for (int i = nd; i < n; i++)
            jv[i] = 0.0;
    }
    for (int i = nd; i < n; i++)
        r[i] = w->hgamma * (r[i] + jv[i]);
    return 0;
}

/* One stage's solve: dense or banded. */
static int solve_stage(ros_work *w, const ros_callbacks *cb, double *r)
{
    if (w->ml >= 0)
        return solve_banded(w, cb, r);
    solve_scaled(w, r);
    return 0;
}

/* y_s = y + sum_j a_j k_j */
static void combine(int n, double *out, const double *y, int m, const double *a,
                    double *const *k)
{
    for (int i = 0; i < n; i++) {
        double s = y[i];
        for (int j = 0; j < m; j++)
            s += a[j] * k[j][i];
        out[i] = s;
    }
}

/* The bordered band's iteration matrix D^-1 (I/(h gamma) - J) D: the band's
 * LU, Z = B^-1 F for the border columns that reach the band, and the LU of the
 * Schur complement S = G - E Z.  Returns 1 if it is singular. */
static int factor_bordered(ros_work *w, double fac)
{
    const int nb = w->nb, kc = w->kc, ml = w->ml, mu = w->mu, m = w->n_dyn - nb;
    const int wj = ml + mu + 1, wl = 2 * ml + mu + 1;
    const double *d = w->scale, *db = w->scale + nb;
    for (int i = 0; i < m; i++) {
        /* row i's entries (i, j) at offset q = j - i + ml of its storage; the
         * offsets outside the matrix and the ml of the fill-in zero */
        const int q0 = i - ml > 0 ? 0 : ml - i, q1 = i + mu < m - 1 ? ml + mu : m - 1 - i + ml;
        const double *ji = w->bj + (size_t)i * (size_t)wj;
        double *li = w->bl + (size_t)i * (size_t)wl;
        const double inv = 1.0 / db[i], *dq = db + i - ml + q0;
        for (int q = 0; q < q0; q++)
            li[q] = 0.0;
        for (int q = q0; q <= q1; q++)
            li[q] = -ji[q] * dq[q - q0] * inv;
        for (int q = q1 + 1; q < wl; q++)
            li[q] = 0.0;
        li[ml] += fac;
    }
    w->stats.lu_decomps++;
    if (band_lu_factor(m, ml, mu, w->bl, w->piv) != 0)
        return 1;
    for (int k = 0; k < m; k++) /* the multipliers side by side, for the solves */
        for (int i = k + 1; i <= k + ml; i++)
            w->lm[(size_t)k * (size_t)ml + (size_t)(i - k - 1)] =
                i < m ? w->bl[(size_t)i * (size_t)wl + (size_t)(k - i + ml)] : 0.0;
    if (nb == 0)
        return 0;
    for (int i = 0; i < nb; i++) {
        for (int j = 0; j < nb; j++)
            w->S[i * nb + j] = -w->G[i * nb + j] * d[j] / d[i];
        w->S[i * nb + i] += fac;
        for (int j = 0; j < kc; j++)
            w->Es[i * kc + j] = -w->E[i * kc + j] * db[j] / d[i];
    }
    for (int j = 0; j < nb; j++) {
        double *z = w->Z + (size_t)j * (size_t)m;
        int any = 0;
        for (int i = 0; i < kc && i < m; i++)
            any |= w->F[i * nb + j] != 0.0;
        w->znz[j] = any;
        if (!any) /* Z's column is zero, and not read (znz) */
            continue;
        memset(z, 0, (size_t)m * sizeof(double));
        for (int i = 0; i < kc && i < m; i++)
            z[i] = -w->F[i * nb + j] * d[j] / db[i];
        band_lu_solve(m, ml, mu, w->bl, w->lm, w->piv, z);
        for (int i = 0; i < nb; i++) {
            double s = 0.0;
            for (int k = 0; k < kc; k++)
                s += w->Es[i * kc + k] * z[k];
            w->S[i * nb + j] -= s;
        }
    }
    return lu_factor(nb, w->S, w->piv_s) != 0;
}

/* W = I/(h gamma) - J, factorised.  Its trailing columns for quadratures are
 * those of I/(h gamma) only, so W is block lower-triangular and only the
 * leading nd x nd block is factorised (see solve_scaled).  That block is
 * equilibrated by the state scales D: the LU is of D^-1 W D, whose entries are
 * comparable even when the states differ by many orders of magnitude
 * (pressures in Pa beside speeds in rad/s).  Returns 1 if W is singular. */
static int factor_iteration_matrix(ros_work *w, double h)
{
    const int n = w->n;
    const double fac = 1.0 / (h * GAMMA);
    const int nd = w->n_dyn;
    const double *d = w->scale;
    w->hgamma = h * GAMMA;
    if (w->ml >= 0)
        return factor_bordered(w, fac);
    for (int i = 0; i < nd; i++)
        for (int j = 0; j < nd; j++)
            w->lu[i * nd + j] = -w->jac[i * n + j] * d[j] / d[i];
    for (int i = 0; i < nd; i++)
        w->lu[i * nd + i] += fac;
    w->stats.lu_decomps++;
    if (lu_factor(nd, w->lu, w->piv) != 0)
        return 1;
    find_nonzeros(w);
    return 0;
}

/* y_new = y_s + k_6 (the method is stiffly accurate), and the RMS norm of the
 * embedded error estimate k_6, each state scaled by rtol (scale_i +
 * max(|y_i|, |y_new,i|)); INFINITY if it is not finite. */
static double new_state_and_error(ros_work *w)
{
    const int n = w->n;
    const double *k5 = w->k[5];
    double s = 0.0;
    for (int i = 0; i < n; i++) {
        w->ynew[i] = w->ys[i] + k5[i];
        const double sk =
            w->rtol * (w->scale[i] + dmax(fabs(w->y[i]), fabs(w->ynew[i])));
        const double e = k5[i] / sk;
        s += e * e;
    }
    const double err = sqrt(s / n);
    return isfinite(err) ? err : INFINITY;
}

/* One Rodas4 step of size h from (w->t, w->y): fills w->ynew, w->k and
 * returns the scaled error norm in *err (1 if W is singular: the caller
 * shrinks h).  The six stages are written out as the method tabulates them,
 * one after the other, rather than as a loop over coefficient tables: each
 * stage's sum has its own form (C21 / h, the stages without a df/dt term, the
 * last two stages' update), and the arithmetic is kept exactly as it is. */
static int attempt(ros_work *w, const ros_callbacks *cb, double h, double *err)
{
    const int n = w->n;
    if (factor_iteration_matrix(w, h))
        return 1;

    double *const *k = w->k;
    const double t = w->t;
    int rc;

    for (int i = 0; i < n; i++)
        k[0][i] = w->f0[i] + h * D1 * w->ft[i];
    if ((rc = solve_stage(w, cb, k[0])))
        return rc;

    const double a2[1] = {A21};
    combine(n, w->ys, w->y, 1, a2, k);
    if ((rc = eval(w, cb, t + C2 * h, w->ys, w->fs)))
        return rc;
    for (int i = 0; i < n; i++)
        k[1][i] = w->fs[i] + C21 / h * k[0][i] + h * D2 * w->ft[i];
    if ((rc = solve_stage(w, cb, k[1])))
        return rc;

    const double a3[2] = {A31, A32};
    combine(n, w->ys, w->y, 2, a3, k);
    if ((rc = eval(w, cb, t + C3 * h, w->ys, w->fs)))
        return rc;
    for (int i = 0; i < n; i++)
        k[2][i] = w->fs[i] + (C31 * k[0][i] + C32 * k[1][i]) / h + h * D3 * w->ft[i];
    if ((rc = solve_stage(w, cb, k[2])))
        return rc;

    const double a4[3] = {A41, A42, A43};
    combine(n, w->ys, w->y, 3, a4, k);
    if ((rc = eval(w, cb, t + C4 * h, w->ys, w->fs)))
        return rc;
    for (int i = 0; i < n; i++)
        k[3][i] = w->fs[i] + (C41 * k[0][i] + C42 * k[1][i] + C43 * k[2][i]) / h +
                  h * D4 * w->ft[i];
    if ((rc = solve_stage(w, cb, k[3])))
        return rc;

    const double a5[4] = {A51, A52, A53, A54};
    combine(n, w->ys, w->y, 4, a5, k);
    if ((rc = eval(w, cb, t + h, w->ys, w->fs)))
        return rc;
    for (int i = 0; i < n; i++)
        k[4][i] =
            w->fs[i] + (C51 * k[0][i] + C52 * k[1][i] + C53 * k[2][i] + C54 * k[3][i]) / h;
    if ((rc = solve_stage(w, cb, k[4])))
        return rc;

    for (int i = 0; i < n; i++)
        w->ys[i] += k[4][i];
    if ((rc = eval(w, cb, t + h, w->ys, w->fs)))
        return rc;
    for (int i = 0; i < n; i++)
        k[5][i] = w->fs[i] + (C61 * k[0][i] + C62 * k[1][i] + C63 * k[2][i] + C64 * k[3][i] +
                              C65 * k[4][i]) /
                                 h;
    if ((rc = solve_stage(w, cb, k[5])))
        return rc;
    *err = new_state_and_error(w);
    return 0;
}

static void build_dense(ros_work *w, double t0, double h)
{
    const int n = w->n;
    double *const *k = w->k;
    for (int i = 0; i < n; i++) {
        w->dense[0][i] = H21 * k[0][i] + H22 * k[1][i] + H23 * k[2][i] + H24 * k[3][i] +
                         H25 * k[4][i];
        w->dense[1][i] = H31 * k[0][i] + H32 * k[1][i] + H33 * k[2][i] + H34 * k[3][i] +
                         H35 * k[4][i];
    }
    memcpy(w->yold, w->y, (size_t)n * sizeof(double));
    w->t_step0 = t0;
    w->h_step = h;
}

/* ---- events -------------------------------------------------------------- */

static void events_at(const ros_callbacks *cb, double t, const double *y, double *g)
{
    cb->events(cb->ctx, t, y, g);
}

/* g_k(dense(t)) */
static double g_dense(ros_work *w, const ros_callbacks *cb, int k, double t)
{
    ros_dense(w, t, w->ys);
    events_at(cb, t, w->ys, w->gtmp);
    return w->gtmp[k];
}

/* Illinois iteration for the sign change of g_k from ga >= 0 at ta to gb < 0
 * at tb; returns a time just past the root (where g_k < 0). */
static double locate(ros_work *w, const ros_callbacks *cb, int k, double ta, double ga,
                     double tb, double gb)
{
    int side = 0;
    const double tol = 1e-12 * dmax(1.0, fabs(tb));
    for (int it = 0; it < 200 && tb - ta > tol; it++) {
        double tm = ta + ga * (tb - ta) / (ga - gb);
        if (!(tm > ta && tm < tb))
            tm = 0.5 * (ta + tb);
        const double gm = g_dense(w, cb, k, tm);
        if (gm < 0.0) {
            tb = tm;
            gb = gm;
            if (side == -1)
                ga *= 0.5;
            side = -1;
        } else {
            ta = tm;
            ga = gm;
            if (side == 1)
                gb *= 0.5;
            side = 1;
        }
    }
    return tb;
}

/* After a mode change the new mode's functions start from >= 0. */
static void fresh_events(ros_work *w, const ros_callbacks *cb)
{
    if (cb->n_events == 0)
        return;
    events_at(cb, w->t, w->y, w->g0);
    for (int k = 0; k < cb->n_events; k++)
        if (!(w->g0[k] >= 0.0))
            w->g0[k] = 0.0;
}

static int check_finite(ros_work *w, const ros_callbacks *cb, const double *y, double t)
{
    for (int i = 0; i < w->n; i++) {
        if (!isfinite(y[i])) {
            if (w->err && w->err_size > 0)
                snprintf(w->err, (size_t)w->err_size,
                         "the solution became non-finite at t = %.9g s: %s = %g (from %s = %g "
                         "at the start of the step)",
                         t, cb->state_name ? cb->state_name(cb->ctx, i) : "state", y[i],
                         cb->state_name ? cb->state_name(cb->ctx, i) : "state", w->y[i]);
            return CST_E_NONFINITE;
        }
    }
    return 0;
}

/* ---- driver, in stages ------------------------------------------------------ */

/* The step size to try from t: the last accepted one (or the fixed step),
 * stretched by up to 5 % to land on t_stop rather than just short of it. */
static double step_to_try(const ros_work *w, double t, double t_stop)
{
    double hmax = t_stop - t;
    if (w->max_step > 0.0)
        hmax = dmin(hmax, w->max_step);
    double h = w->fixed_step > 0.0 ? w->fixed_step : w->h;
    if (h >= hmax || t + 1.05 * h >= t_stop)
        h = dmin(hmax, h * 1.05);
    return h;
}

/* Attempt steps from (w->t, w->y), shrinking *h until the error test passes
 * (a fixed step is taken as it is).  On success *err is the step's error norm
 * and *tries the number of rejections. */
static int attempt_until_accepted(ros_work *w, const ros_callbacks *cb, double *h, double *err,
                                  int *tries)
{
    const double t = w->t;
    *tries = 0;
    for (;;) {
        int rc = attempt(w, cb, *h, err);
        if (rc < 0)
            return rc;
        if (rc > 0)
            *err = INFINITY; /* singular iteration matrix */
        if (w->fixed_step > 0.0) {
            if (isfinite(*err))
                return 0;
            rc = check_finite(w, cb, w->ynew, t + *h);
            return rc ? rc : fail(w, CST_E_NONFINITE, "fixed step produced a non-finite state");
        }
        if (*err <= 1.0)
            return 0;
        w->stats.rejected++;
        const double f = isfinite(*err) ? dmax(0.2, 0.9 * pow(*err, -0.25)) : 0.25;
        *h *= f;
        if (++*tries > 60 || *h < 16.0 * DBL_EPSILON * dmax(1.0, fabs(t))) {
            if (!isfinite(*err) && (rc = check_finite(w, cb, w->ynew, t + *h)))
                return rc;
            char msg[160];
            snprintf(msg, sizeof msg, "step size underflow at t = %.9g s (h = %.3g s)", t, *h);
            return fail(w, CST_E_SOLVER, msg);
        }
    }
}

/* Step size after an accepted step of size h with error err (no larger than
 * h after a rejection). */
static double next_step_size(const ros_work *w, double h, double err, int tries)
{
    if (w->fixed_step > 0.0)
        return h;
    const double f = err > 0.0 ? 0.9 * pow(err, -0.25) : 6.0;
    const double hnew = h * dmin(6.0, dmax(0.2, f));
    return tries > 0 ? dmin(hnew, h) : hnew;
}

/* The first state event in (t, t1] on the step's dense output: its slot, or
 * -1, with *tev just past its root. */
static int first_event(ros_work *w, const ros_callbacks *cb, double t, double t1, double *tev)
{
    int kev = -1;
    *tev = t1;
    if (cb->n_events == 0)
        return -1;
    events_at(cb, t1, w->ynew, w->g1);
    for (int k = 0; k < cb->n_events; k++) {
        if (w->g0[k] >= 0.0 && w->g1[k] < 0.0) {
            const double tk = locate(w, cb, k, t, w->g0[k], t1, w->g1[k]);
            if (tk < *tev || kev < 0) {
                *tev = tk;
                kev = k;
            }
        }
    }
    return kev;
}

/* A mode that flips back and forth without time passing has no consistent
 * solution (a Zeno sequence): stop and say which. */
static int check_zeno(ros_work *w, const ros_callbacks *cb, int kev, double tev)
{
    if (tev - w->zeno_t0 > 1e-6 * dmax(1.0, fabs(tev))) {
        w->zeno_t0 = tev;
        w->zeno_count = 0;
    }
    if (++w->zeno_count <= 200)
        return 0;
    char msg[200];
    snprintf(msg, sizeof msg,
             "the %s switch flips back and forth at t = %.9g s without time passing: "
             "the model has no consistent state there",
             cb->event_name ? cb->event_name(cb->ctx, kev) : "event", tev);
    return fail(w, CST_E_SOLVER, msg);
}

/* Cut the step at the event kev located at tev: the piece up to it is
 * accepted, the mode switches there (and a breakpoint within rounding of it
 * is passed with it), and the next step starts from the event. */
static int stop_at_event(ros_work *w, const ros_callbacks *cb, int kev, double t, double tev,
                         double t_bp, double hnew)
{
    /* an event a hair before a breakpoint is moved onto it; else the
     * breakpoint would lie inside the tolerance of the restart time and be
     * passed over */
    const int at_bp = isfinite(t_bp) && t_bp - tev <= 1e-10 * dmax(1.0, fabs(t_bp));
    if (at_bp)
        tev = t_bp;
    int rc = cb->on_step(cb->ctx, w, t, tev);
    if (rc)
        return rc;
    ros_dense(w, tev, w->ys);
    memcpy(w->y, w->ys, (size_t)w->n * sizeof(double));
    w->t = tev;
    w->stats.events++;
    if ((rc = check_zeno(w, cb, kev, tev)))
        return rc;
    cb->set_anchor(cb->ctx, tev);
    if ((rc = cb->on_event(cb->ctx, kev, tev, w->y)))
        return rc;
    if (at_bp) {
        w->stats.time_events++;
        if ((rc = cb->on_breakpoint(cb->ctx, tev, w->y)))
            return rc;
    }
    fresh_events(w, cb);
    w->h = dmax(hnew, 1e-6 * dmax(1.0, fabs(tev)));
    return 0;
}

/* Accept the whole step to t1; a breakpoint reached there switches modes. */
static int finish_step(ros_work *w, const ros_callbacks *cb, double t, double t1, int land,
                       double t_bp, double hnew)
{
    int rc = cb->on_step(cb->ctx, w, t, t1);
    if (rc)
        return rc;
    memcpy(w->y, w->ynew, (size_t)w->n * sizeof(double));
    w->t = t1;
    if (cb->n_events > 0)
        memcpy(w->g0, w->g1, (size_t)cb->n_events * sizeof(double));
    if (land && t1 >= t_bp) {
        w->stats.time_events++;
        cb->set_anchor(cb->ctx, t1);
        if ((rc = cb->on_breakpoint(cb->ctx, t1, w->y)))
            return rc;
        fresh_events(w, cb);
    }
    /* a step that was cut short by a breakpoint says little about the step
     * size the error allows */
    w->h = land ? dmax(hnew, w->h) : hnew;
    return 0;
}

/* One step from w->t towards t_target: linearise, attempt until the error
 * test passes, then stop at the first state event inside the step or accept
 * it whole (landing exactly on a breakpoint or the target). */
static int one_step(ros_work *w, const ros_callbacks *cb, double t_target)
{
    const double t = w->t;
    const double t_bp = cb->next_breakpoint(cb->ctx, t);
    const double t_stop = dmin(t_bp, t_target);
    double h = step_to_try(w, t, t_stop);
    cb->set_anchor(cb->ctx, t);
    int rc = linearize(w, cb);
    if (rc)
        return rc;
    double err = 0.0;
    int tries = 0;
    if ((rc = attempt_until_accepted(w, cb, &h, &err, &tries)))
        return rc;
    w->stats.steps++;
    if ((rc = check_finite(w, cb, w->ynew, t + h)))
        return rc;
    const double hnew = next_step_size(w, h, err, tries);
    const int land = (h >= t_stop - t);
    const double t1 = land ? t_stop : t + h;
    build_dense(w, t, t1 - t);
    double tev;
    const int kev = first_event(w, cb, t, t1, &tev);
    if (kev >= 0)
        return stop_at_event(w, cb, kev, t, tev, t_bp, hnew);
    return finish_step(w, cb, t, t1, land, t_bp, hnew);
}

/* The step that bounds every step from t, if any (fixed, or the largest),
 * and what it is, for messages. */
static double step_cap(const ros_work *w, const char **what)
{
    if (w->fixed_step > 0.0) {
        *what = "fixed step";
        return w->fixed_step;
    }
    *what = w->max_step_is ? w->max_step_is : "maximum step";
    return w->max_step;
}

/* Refuse at once a step that the time cannot resolve, or a fixed or largest
 * step that would take more steps than the budget to reach t_target. */
static int check_step_cap(ros_work *w, double t_target)
{
    const char *what;
    const double cap = step_cap(w, &what);
    if (!(cap > 0.0))
        return 0;
    char msg[300];
    const double resolved = 64.0 * DBL_EPSILON * dmax(1.0, dmax(fabs(w->t), fabs(t_target)));
    if (cap < resolved) {
        snprintf(msg, sizeof msg,
                 "the %s of %.3g s is below the smallest step the time resolves at "
                 "t = %.9g s (%.3g s)", what, cap, t_target, resolved);
        return fail(w, CST_E_SOLVER, msg);
    }
    const double need = (t_target - w->t) / cap;
    if (need > w->max_steps) {
        snprintf(msg, sizeof msg,
                 "reaching t = %.9g s from t = %.9g s with the %s of %.3g s takes %.3g "
                 "steps, more than the step budget of %.0f steps per call",
                 t_target, w->t, what, cap, need, w->max_steps);
        return fail(w, CST_E_SOLVER, msg);
    }
    return 0;
}

/* The budget is used up: say where, with which step, and why the steps are
 * that small. */
static int out_of_budget(ros_work *w, double t_target)
{
    const char *what;
    const double cap = step_cap(w, &what);
    char why[160];
    if (cap > 0.0 && w->h >= 0.99 * cap)
        snprintf(why, sizeof why, "the %s (%.3g s) bounds the steps", what, cap);
    else
        snprintf(why, sizeof why, "%s",
                 "the error test keeps the steps this small (a stiff or fast-changing model: "
                 "check the inputs and parameters)");
    char msg[420];
    snprintf(msg, sizeof msg,
             "step budget of %.0f steps per call used up at t = %.9g s with a step of %.3g s, "
             "%.9g s short of t = %.9g s: %s", w->max_steps, w->t, w->h, t_target - w->t,
             t_target, why);
    return fail(w, CST_E_SOLVER, msg);
}

void ros_first_step(ros_work *w, double t_target)
{
    if (!(w->h > 0.0))
        w->h = dmin(1e-3, 1e-3 * (t_target - w->t));
}

int ros_advance(ros_work *w, const ros_callbacks *cb, double t_target)
{
    const double wall0 = now_seconds();
    int rc = 0;
    double steps = 0.0;
    if (!(t_target > w->t))
        return 0;
    if ((rc = check_step_cap(w, t_target)))
        return rc;
    ros_first_step(w, t_target);
    cb->set_anchor(cb->ctx, w->t);
    fresh_events(w, cb);
    while (w->t < t_target) {
        if (++steps > w->max_steps) {
            rc = out_of_budget(w, t_target);
            break;
        }
        if (cst_stop_requested()) {
            rc = fail(w, CST_E_STOPPED, "stopped on request (interrupted)");
            break;
        }
        if ((rc = one_step(w, cb, t_target)))
            break;
    }
    w->stats.wall_time += now_seconds() - wall0;
    return rc;
}

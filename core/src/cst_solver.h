/*
 * The generic integrator of the core (solver.c): it sees a state vector, a
 * right-hand side, event functions and breakpoints, nothing of the model.
 */
#ifndef CST_SOLVER_H
#define CST_SOLVER_H

#include "cstsim.h"

/* A generic adaptive Rosenbrock integrator (Rodas4, order 4(3), L-stable,
 * stiffly accurate) with a finite-difference dense Jacobian, dense output,
 * state-event location and time breakpoints.  It sees only a state vector and
 * the callbacks below. */
typedef struct ros_work ros_work;

typedef struct ros_callbacks {
    void *ctx;
    /* f = dy/dt in the current mode; returns 0 or a negative CST_E_* code */
    int (*rhs)(void *ctx, double t, const double *y, double *f);
    /* g[k] >= 0 while discrete mode k is consistent; a sign change to < 0
     * inside a step is located and passed to on_event */
    int n_events;
    void (*events)(void *ctx, double t, const double *y, double *g);
    int (*on_event)(void *ctx, int k, double t, double *y);
    /* an accepted piece [t0, t1] of the solution; ros_dense() is valid on it */
    int (*on_step)(void *ctx, const ros_work *w, double t0, double t1);
    /* next time breakpoint strictly after t, INFINITY if none */
    double (*next_breakpoint)(void *ctx, double t);
    /* t has reached a breakpoint: switch modes */
    int (*on_breakpoint)(void *ctx, double t, double *y);
    /* the solver is about to evaluate the RHS on a step starting at t */
    void (*set_anchor)(void *ctx, double t);
    /* names of state i and event k, for error messages */
    const char *(*state_name)(void *ctx, int i);
    const char *(*event_name)(void *ctx, int k);
    /* Optional, for a bordered band (both or neither): the rates of the border's
     * nb states alone, bit for bit rhs's; and the band block of J analytically,
     * into bj (row i's entry (i, j) at bj[i (ml + mu + 1) + j - i + ml], zeroed on
     * entry) with the band's first kc rows' derivatives by the border's states
     * into F (kc x nb, zeroed on entry).  The border's rows are then differenced
     * with rhs_border alone. */
    int (*rhs_border)(void *ctx, double t, const double *y, double *f);
    int (*band_jacobian)(void *ctx, double t, const double *y, double *bj, double *F);
    /* Optional, with band_jacobian: the rows of the quadratures that rhs_border
     * does not give (at most ROS_QUAD_ROWS), analytically: their indices into
     * qi and each row's derivatives by the n_dyn leading states into jq (row q
     * at jq[q n_dyn], zeroed on entry); returns their count.  The quadratures'
     * rows then enter each stage as these rows' products and a directional
     * difference of rhs_border (which must give every other quadrature's rate),
     * not of the whole rhs. */
    int (*quad_jacobian)(void *ctx, double t, const double *y, double *jq, int *qi);
    /* Optional, for the dense path: f = dy/dt, bit for bit rhs's, and J (n x n,
     * row-major, every row, the quadratures' too) analytically, from one
     * evaluation; the time column stays a difference */
    int (*jacobian)(void *ctx, double t, const double *y, double *f, double *jac);
} ros_callbacks;

#define ROS_QUAD_ROWS 4

struct ros_work {
    int n;
    double t, h;
    double rtol, max_step, fixed_step;
    double max_steps;        /* step budget of one ros_advance call */
    const char *max_step_is; /* what sets max_step, for messages (NULL: the setting) */
    double *y;       /* current state */
    double *scale;   /* nominal magnitude per state: atol_i = rtol * scale_i */
    int *jac_skip;   /* 1 = the column is known to be zero (quadratures) */
    /* work arrays */
    double *f0, *ft, *ys, *fs, *ynew, *k[6], *dense[2], *yold;
    double *jac, *lu, *g0, *g1, *gtmp;
    int *piv;
    /* The dense path's nonzeros, found after each factorisation, for the
     * stages' solves: its LU's by nz_l and nz_u (lu_nonzeros), then the columns
     * of the quadratures' row nd + q of J at nz[nz_q[q] .. nz_q[q + 1] - 1]. */
    int *nz, *nz_l, *nz_u, *nz_q;
    /* A bordered band (ros_create_banded), ml = -1 for dense: the leading nb
     * states are a dense border, the next n_dyn - nb a band of bandwidths ml,
     * mu; the border's rows reach the first kc band states and the first kc
     * band rows the border's states, nothing else couples them.  The
     * quadratures' rows then enter as directional derivatives. */
    int ml, mu, nb, kc;
    double *bj, *bl;      /* the band of J and of the iteration matrix's LU */
    double *G, *E, *F;    /* J's border blocks: nb x nb, nb x kc, kc x nb */
    double *S, *Es, *Z;   /* Schur complement (LU), scaled E, B^-1 F (columns) */
    double *lm;           /* the band LU's multipliers, column by column */
    int *piv_s, *znz;     /* pivots of S; border columns with a nonzero F */
    int *reach;           /* border columns whose F may be nonzero (all, unless the
                           * caller says which; the others share the band's colours) */
    double *yq, *fq;      /* the state and rates of a directional derivative */
    double *jq;           /* quad_jacobian's rows (ROS_QUAD_ROWS x n_dyn) */
    int qi[ROS_QUAD_ROWS], nqa; /* their quadratures, how many (-1: none asked) */
    int q0[ROS_QUAD_ROWS], q1[ROS_QUAD_ROWS]; /* each row's nonzeros: columns q0 .. q1 - 1 */
    int n_dyn;      /* leading states that are not quadratures */
    double hgamma;  /* h * gamma of the current iteration matrix */
    double t_step0, h_step; /* the last accepted piece, for ros_dense */
    cst_stats stats;
    double zeno_t0; /* start of the current burst of events */
    int zeno_count;
    char *err;      /* message buffer (owned by the model) */
    int err_size;
};

ros_work *ros_create(int n, int n_events);
/* The same with a bordered banded Jacobian (see ml, mu, nb, kc above; coloured
 * finite differences) and a banded LU with partial pivoting and the Schur
 * complement of the border. */
ros_work *ros_create_banded(int n, int n_events, int nb, int kc, int ml, int mu);
void ros_destroy(ros_work *w);
/* Start at (t, y): y is copied. */
void ros_start(ros_work *w, double t, const double *y);
/* The first step size towards t_target, unless a step has been taken: what
 * ros_advance starts with (a run in pieces sets it for the whole run). */
void ros_first_step(ros_work *w, double t_target);
/* Integrate to exactly t_target. */
int ros_advance(ros_work *w, const ros_callbacks *cb, double t_target);
/* Interpolated state at t within the last accepted piece. */
void ros_dense(const ros_work *w, double t, double *y);
/* The same for the leading k states alone, and for state i alone: each value
 * bit for bit ros_dense's, for callers that need no more. */
void ros_dense_leading(const ros_work *w, double t, int k, double *y);
double ros_dense_one(const ros_work *w, double t, int i);

/* small dense linear algebra */
int lu_factor(int n, double *a, int *piv);
void lu_solve(int n, const double *lu, const int *piv, double *b);
/* The nonzeros of such an LU off its diagonal: the rows of L's column k at
 * nz[l[k] .. l[k + 1] - 1], the columns of U's row i at nz[u[i] .. u[i + 1] - 1]
 * (increasing; nz holds n (n - 1) at most, l and u n + 1); returns their count.
 * lu_solve_nonzeros is lu_solve over them: the same values, but for the sign of
 * a zero. */
int lu_nonzeros(int n, const double *lu, int *nz, int *l, int *u);
void lu_solve_nonzeros(int n, const double *lu, const int *piv, const int *nz, const int *l,
                       const int *u, double *b);
/* banded LU: a holds row i's columns i - ml .. i + mu + ml at
 * a[i * (2 ml + mu + 1) + (j - i + ml)], the last ml of them zero on entry */
int band_lu_factor(int n, int ml, int mu, double *a, int *piv);
/* lm: the multipliers side by side (lm[k ml + i - k - 1] = (i, k)), as
 * factor_bordered copies them from a */
void band_lu_solve(int n, int ml, int mu, const double *a, const double *lm, const int *piv,
                   double *b);

#endif

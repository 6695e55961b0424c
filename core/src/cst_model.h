/*
 * The model: its setup, the components it is assembled from, its state
 * layout, discrete modes and the bookkeeping of a run.  Nothing here is part
 * of the public API (cstsim.h).
 *
 * Files, by what they do with a model:
 *   model.c     one evaluation of all components (model_eval), the right-hand
 *               side, the event functions, the outputs, the solver's callbacks
 *   modes.c     switching discrete modes at events, time breakpoints, the HTC
 *               delay's history samples and the bookkeeping of a run
 *   init.c      cst_initialize in stages: settings, derived constants, state
 *               layout, initial state, bumpless start, error scales
 *   exchange.c  Model Exchange and co-simulation entry points
 *   validate.c  which parameters a configuration needs, and their rules
 *   api.c       lifetime, setup, running, results;  tables.c the tables;
 *   state.c     saved states;  report.c messages;  batch.c, replay.c
 */
#ifndef CST_MODEL_H
#define CST_MODEL_H

#include "cst_components.h"
#include "cst_solver.h"

#define CST_HISTORY_CAP 8192
#define CST_EVENT_LOG_CAP 1024
#define CST_DELAYED_BP_CAP 512
#define CST_ERR_SIZE 512

/* discrete modes (the carrier's CAR_* are load.c's, the lag's LAG_* thermal.c's) */
enum { RING_SLIP_POS = 0, RING_SLIP_NEG = 1, RING_LOCKED = 2 };
enum { TREND_UP = 0, TREND_DOWN = 1 };
/* event slots */
enum {
    EV_RING,
    EV_CARRIER,
    EV_RING_PI,
    EV_MOTOR_PI,
    EV_ENGAGE,
    EV_LAG,
    EV_CELL_F,
    EV_CELL_N,
    EV_TREND, /* last: it locates the summary's peak only, and is not reported to
               * importers (cst_event_indicator_count leaves it out) */
    N_EV
};

struct cst_model {
    double p[CST_NUM_PARAMS];
    htc_table htc;
    cst_signal sig[CST_NUM_SIGNALS];
    double rtol, max_step, fixed_step;
    double step_budget; /* most steps per call (cst_set_step_budget) */

    int initialized;
    /* settings, fixed by cst_initialize */
    int kin, ctrl, motor, load, lockup, map_scaling;
    int use_table, has_lag, has_delay, has_friction;

    /* components and derived constants, from the parameters (model_derive,
     * again whenever a tunable parameter changes) */
    double alpha, n12; /* alpha = r_S / r_R (Eq. 3.3), n12 = N2 / N1 */
    gearbox gear;
    clutch_law clutch;
    disc_thermal disc;
    htc_source htc_src;
    valve_sequence valve;
    conveyor conv;
    pi_gains ring_pi, motor_pi;
    double w_motor, w_ring_free, delay;

    /* state layout (-1 = absent) */
    int n;
    int ix_wS, ix_wC, ix_wR, ix_Iring, ix_Imot, ix_p, ix_T, ix_h, ix_Q, ix_Qcool, ix_Win,
        ix_Wload;

    /* discrete state */
    int m_ring, m_car, m_rpi, m_mpi, m_eng, m_lag, m_trend, m_cell_f, m_cell_n;
    double anchor;

    double *bp; /* static breakpoints, sorted */
    int nbp;
    double dbp[CST_DELAYED_BP_CAP]; /* breakpoints delayed by the HTC delay */
    int ndbp;
    htc_history hist;
    ros_work *w;
    double *scratch; /* one state vector */

    /* bookkeeping of the run */
    double t0, T0, ke0;
    double peak_T, peak_t, lockup_t, breakaway_t;
    double edge_t; /* first time the HTC table is read at its grid's edge in slip */
    /* time spent in the modes, accumulated per accepted step up to acct_t:
     * slipping, and slipping with the HTC table read at its grid's edge;
     * whether the peak so far was reached so */
    double acct_t, slip_dur, edge_dur;
    int peak_at_edge;
    double ev_t[CST_EVENT_LOG_CAP];
    int ev_k[CST_EVENT_LOG_CAP];
    int nev;
    double *rows;
    int max_rows, nrows;
    double out_t0, out_dt, out_end;

    char err[CST_ERR_SIZE];
};

/* a model parameter by its id, e.g. P(m, RING_RADIUS) */
#define P(m, id) ((m)->p[CST_P_##id])

/* Everything one evaluation of the model at (t, y) in its current modes gives:
 * what the right-hand side, the event functions and the outputs need. */
typedef struct alg {
    double wS, wC, wR, wm;
    double tau[3]; /* sun, load, clutch */
    double a[3], F;
    double tau_m;
    double p_cmd, p, F_app, mu, cap, power;
    double T, T_amb, F_lk, n_lk, h_now, h_in, h, P_rem, dT;
    double w_ref, e_ring, u_ring, e_mot, u_mot;
    int ring_pi_active, motor_pi_active;
} alg;

static inline int model_has_signal(const cst_model *m, int s)
{
    return m->sig[s].n > 0;
}

/* an input at time t, in the piece of its table that holds the anchor */
static inline double model_signal(const cst_model *m, int s, double t)
{
    return signal_eval(&m->sig[s], t, m->anchor);
}

/* the clutch is driven by its pressure (ring-speed PI on pressure, or a valve command) */
static inline int model_is_pressure(const cst_model *m)
{
    return m->ctrl == CST_CTRL_PRESSURE_PI || m->ctrl == CST_CTRL_PRESSURE_COMMAND;
}

/* model.c */
int model_eval(cst_model *m, double t, const double *y, alg *a);
int model_rhs(void *ctx, double t, const double *y, double *f);
void model_events_from(const cst_model *m, const alg *a, double *g);
void model_outputs(cst_model *m, double t, const double *y, double *out);
const char *model_state_name(const cst_model *m, int i);
int model_advance(cst_model *m, double t_target);
double output_time(const cst_model *m, int row);

/* modes.c */
int model_switch_mode(cst_model *m, int k, double t, const double *y);
int model_settle_modes(cst_model *m, double t, double *y, int located);
int model_on_event(void *ctx, int k, double t, double *y);
int model_on_breakpoint(void *ctx, double t, double *y);
double model_next_breakpoint(void *ctx, double t);
int model_record_htc(cst_model *m, double t, const double *y, int force);
void model_add_delayed_breakpoint(cst_model *m, double t);
int model_build_breakpoints(cst_model *m);
int model_table_at_edge(const cst_model *m);
void model_note_time(cst_model *m, double t);
void model_note_peak(cst_model *m, double t, double T);

/* init.c */
int model_initialize(cst_model *m, double t0);
void model_derive(cst_model *m);

/* replay.c: Theta_clutch and Theta_load of Eqs. 7.3 and 7.2 (CST_E_PARAM
 * without a valid gearbox) */
int replay_torque_ratios(const cst_model *m, double *theta_clutch, double *theta_load);

/* validate.c */
int model_features(const cst_model *m);

/* api.c: free the setup (HTC table, signals) of a model, leaving it empty */
void model_free_setup(cst_model *m);

/* report.c */
int set_error(cst_model *m, int code, const char *fmt, ...);
/* Problems found by validation: one line "dotted.name<TAB>reason" each, in
 * buf (truncated to size), all of them counted. */
typedef struct problems {
    char *buf;
    int size, used, count;
} problems;
problems problems_start(char *buf, int size);
void problem(problems *pr, const char *key, const char *fmt, ...);
/* The first line of a report, "key<TAB>reason", as "key reason" (in place). */
const char *first_problem(char *report);

#endif

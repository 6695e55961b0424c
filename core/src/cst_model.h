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

#include "cst_belt.h"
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
    motor_curve curve; /* the induction motor's curve as points (cst_set_motor_curve) */
    cst_signal sig[CST_NUM_SIGNALS];
    double rtol, max_step, fixed_step;
    double step_budget; /* most steps per call (cst_set_step_budget) */
    int jac_differences; /* 1: the solver differences the Jacobian even where
                          * model_jacobian covers it (cst_set_jacobian) */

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
    belt_line belt; /* load.model = belt (has_belt); belt.n > 0: elastic */
    int has_belt;
    pi_gains ring_pi, motor_pi;
    induction_motor im; /* motor.model = induction */
    double w_motor, w_ring_free, delay;

    /* cooling options (docs/model.md, Cooling), fixed by cst_initialize */
    int groove;      /* groove-flow HTC (C15-C24) */
    int limit;       /* the stream limit (C25-C27) */
    int three_node;  /* three-node pack (C40-C46) */
    int stream;      /* a lube flow is given (C9) */
    int sump, cooler, pack_oil;
    int drag_varies; /* viscous drag from the oil at T_in (C6) */
    oil_props oil;
    groove_law grv;
    cooler_law cool;
    disc_node dnode;
    double lube_flow, sump_mass, pack_oil_mass; /* Q [m^3/s], M_s, M_po [kg] */
    htc_history hist_f; /* F_app beside |omega_slip| in hist (groove-flow's delay, C8) */
    /* the thermal states a duty carries into the next start (cst_set_carry) */
    int has_carry;
    double carry[CST_CARRY_COUNT];

    /* state layout (-1 = absent) */
    int n;
    int ix_wS, ix_wC, ix_wR, ix_Iring, ix_Imot, ix_p, ix_T, ix_h, ix_Q, ix_Qcool, ix_Win,
        ix_Wload;
    /* the elastic belt: its states from ix_belt (cst_belt.h), its quadratures
     * (resistance, damper and take-up friction work, take-up position) */
    int ix_belt, ix_Wres, ix_Wdamp, ix_Wfric, ix_x;
    double *belt_T;    /* 2N element tensions of the last evaluation (return, carry) */
    double *belt_rows; /* cst_belt_set_rows's buffer for the next run, or NULL */
    int belt_max_rows;
    double belt_sum[CST_NUM_BELT_SUMMARY];
    /* cooling (docs/model.md, Cooling): friction-disc cores, pack oil, sump; the
     * reservoir's, cooler's and case's heat (quadratures) */
    int ix_Td, ix_Tpo, ix_Ts, ix_Qres, ix_Qcooler, ix_Qcase, ix_Qmesh;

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
    double *dense_y; /* another, for the damage integrals */
    /* the oil's properties at the last T_in, T_SD and film temperature evaluated
     * (most evaluations of a step, and the Jacobian's columns of the mechanical
     * states, see the same temperatures); T = NaN: empty */
    oil_point *oil_cache;
    /* the groove-flow terms at the last (T_in, T_SD, mdot) evaluated, likewise */
    struct groove_cache {
        double T_in, T_sd, mdot, h_g, re, sf;
    } *groove_cache;

    /* bookkeeping of the run */
    double t0, T0, ke0;
    double peak_T, peak_t, lockup_t, breakaway_t;
    double edge_t; /* first time the HTC table is read at its grid's edge in slip */
    /* time spent in the modes, accumulated per accepted step up to acct_t:
     * slipping, and slipping with the HTC table read at its grid's edge;
     * whether the peak so far was reached so */
    double acct_t, slip_dur, edge_dur;
    int peak_at_edge;
    /* peaks of the oil path since the last cst_mark, at the ends of accepted pieces */
    double peak_out, peak_sump;
    double peak_current; /* the motor's line current, likewise */
    /* initial temperatures of the cooling stores, for the stored heat */
    double Td0, Tpo0, Ts0;
    /* damage indices (C51, C52), integrated from the dense output of each
     * accepted piece (no states: a thesis run takes the same steps), to dmg_t */
    double dmg_t, ox_index, above_time, above_ks;
    /* the rates at dmg_t, for the trapezoids of model exchange (cst_completed_step),
     * where no dense output exists */
    double dmg_ox_rate, dmg_gap; /* [h/s], T_SD - T_lim [K] */
    /* the same at the output row being written (model_outputs), if dmg_row */
    int dmg_row;
    double row_ox, row_above_time, row_above_ks;
    double ev_t[CST_EVENT_LOG_CAP];
    int ev_k[CST_EVENT_LOG_CAP];
    int nev;
    double *rows;
    int max_rows, nrows;
    double out_t0, out_dt, out_end;

    /* several drives on the belt (drives.c, docs/model.md section 14).  A master's
     * followers, each a model of its own whose states follow the master's in one
     * vector; a follower's host (its master), the first of its states (base) and
     * the end of them (n_end; the master's own states are 0 .. n_end - 1, m->n is
     * the whole vector's length in every model of it); a follower borrows its
     * master's solver (w) and writes its rows into drive_rows during the
     * master's run. */
    struct cst_model *drive[CST_MAX_DRIVES - 1];
    int n_drives;
    struct cst_model *host;
    int base, n_end;
    int drive_node; /* a follower's node: N the tail pulley, 1 .. N-1 the carry strand's */
    double *drive_rows;
    int drive_max_rows;

    char err[CST_ERR_SIZE];
    char state_name[64]; /* the name cst_state_name gave last (belt_io.c) */
};

/* a model parameter by its id, e.g. P(m, RING_RADIUS) */
#define P(m, id) ((m)->p[CST_P_##id])

/* Everything one evaluation of the model at (t, y) in its current modes gives:
 * what the right-hand side, the event functions and the outputs need. */
typedef struct alg {
    double wS, wC, wR, wm;
    double tau[3]; /* sun, load, clutch */
    double a[3], F;
    double tau_m, I_m; /* motor torque [N m], line current [A] */
    double p_cmd, p, F_app, mu, cap, power;
    double T, T_amb, F_lk, n_lk, h_now, h_in, h, P_rem, dT;
    /* cooling: the oil path and the pack (docs/model.md, Cooling) */
    double mdot, T_in, T_out, T_d, T_po, T_s, T_air, q_cooler, q_case, q_pack, q_out;
    double h_eff, eps, re, dTd, dTpo, dTs;
    double h_g; /* the groove term C_g h_g of groove flow (C21), before f_p and s_h */
    double p_mesh; /* the meshes' and bearings' loss (C39) [W] */
    double w_ref, e_ring, u_ring, e_mot, u_mot;
    int ring_pi_active, motor_pi_active;
    belt_forces belt; /* the elastic belt's, when it has one */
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
/* the HTC's undelayed drivers alone (a->h_now, or groove flow's a->n_lk and
 * a->F_lk), with no more of the model than they need */
int model_htc_drivers(cst_model *m, double t, const double *y, alg *a);

/* groove flow's delayed drivers (C8): |omega_slip| and the applied force */
static inline void model_groove_drivers(alg *a)
{
    a->n_lk = fabs(a->wR);
    a->F_lk = dmax(a->F_app, 0.0);
}
int model_rhs(void *ctx, double t, const double *y, double *f);

/* jacobian.c: J = df/dy (n x n, row-major, every row) analytically at the
 * evaluation a of (t, y) in the current modes, for the configurations
 * model_jacobian_covered accepts */
#define JAC_MAX_DYN 8 /* the dynamic states: the speeds, two PIs, pressure, T_SD, h */
int model_jacobian_covered(const cst_model *m);
int model_jacobian(cst_model *m, double t, const alg *a, double *jac);
void model_events_from(const cst_model *m, const alg *a, double *g);
void model_outputs(cst_model *m, double t, const double *y, double *out);
double model_heat_stored(const cst_model *m, const double *y);
const char *model_state_name(const cst_model *m, int i);
int model_advance(cst_model *m, double t_target);
double output_time(const cst_model *m, int row);

/* belt_io.c: the belt's output row and summary bookkeeping */
void model_belt_outputs(cst_model *m, double t, const double *y, double *out);
void model_belt_row(cst_model *m, int row, double t, const double *y);
void model_belt_note(cst_model *m, double t, double t_prev, const double *y);
void model_belt_start(cst_model *m, const double *y);
void belt_error_scales(const cst_model *m, double speed_scale, double power_scale, double *sc,
                       int *jac_skip);
void belt_derived(const cst_model *m, double *out);
int belt_param_used(const cst_model *m, int id);
const char *belt_state_name(const cst_model *m, int i);

/* modes.c */
int model_switch_mode(cst_model *m, int k, double t, const double *y);
int model_settle_modes(cst_model *m, double t, double *y, int located);
int model_on_event(void *ctx, int k, double t, double *y);
int model_on_breakpoint(void *ctx, double t, double *y);
double model_next_breakpoint(void *ctx, double t);
int model_record_htc(cst_model *m, double t, const double *y, int force);
void model_note_oil_peaks(cst_model *m, double T_out, double T_sump);
void model_note_current(cst_model *m, const double *y);
void model_note_damage(cst_model *m, const ros_work *w, double t0, double t1, double t_row);
void model_start_damage(cst_model *m, double t, const double *y);
void model_note_damage_at(cst_model *m, double t, const double *y);
void model_add_delayed_breakpoint(cst_model *m, double t);
int model_build_breakpoints(cst_model *m);
int model_table_at_edge(const cst_model *m);
void model_note_time(cst_model *m, double t);
void model_note_peak(cst_model *m, double t, double T);

/* init.c (the stages of model_initialize, which drives.c runs for a master and
 * its followers) */
int model_initialize(cst_model *m, double t0);
void model_derive(cst_model *m);
int model_prepare(cst_model *m);
int model_lay_out(cst_model *m, int base);
int model_allocate(cst_model *m, int n, int n_events);
void model_initial_state(cst_model *m, double t0, double *y);
int model_start_state(cst_model *m, double t0, double *y, alg *a);
void model_start(cst_model *m, double t0, const double *y, const alg *a);

/* drives.c: several drives (docs/model.md section 14) */
extern const ros_callbacks drives_callbacks;
const belt_pins *drives_pins(const cst_model *m, const double *y, belt_pins *buf);
int drives_node(const cst_model *f);
double drives_follower_torque(const cst_model *f, const double *y, double wC);
double drives_share_error(const cst_model *f, double t, const double *y, const alg *a);
void drives_pulley_tensions(const cst_model *f, const double *y, double *t1, double *t2);
double drives_slip_limit(const cst_model *f);
double drives_steady_tension(const cst_model *m);
int drives_initialize(cst_model *m, double t0);
void drives_run_begin(cst_model *m, double t);
void drives_run_end(cst_model *m, int rc);
int model_on_step(void *ctx, const ros_work *w, double t0, double t1);
void model_events_cb(void *ctx, double t, const double *y, double *g);
const char *model_event_name(int k);

/* replay.c: Theta_clutch and Theta_load of Eqs. 7.3 and 7.2 (CST_E_PARAM
 * without a valid gearbox) */
int replay_torque_ratios(const cst_model *m, double *theta_clutch, double *theta_load);

/* validate.c */
int model_features(const cst_model *m);

/* api.c: free the setup (HTC table, motor curve, signals) of a model, leaving it empty */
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
/* belt_io.c: the belt's rules between parameters (validate.c's check_relations) */
void belt_check(const cst_model *m, problems *pr);
/* drives.c: the rules of several drives (validate.c's check_relations) */
void drives_check(const cst_model *m, problems *pr);

#endif

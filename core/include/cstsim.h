/*
 * cstsim: simulation core of a Controlled Start Transmission (CST).
 *
 * Plain C11 API shared by the Python binding and the FMI adapter.  No globals:
 * every function works on the cst_model it is given, so several models may run
 * side by side in threads.  Memory is allocated in cst_create() and
 * cst_initialize() only, never while integrating.
 *
 * Typical use:
 *   cst_model *m = cst_create();
 *   cst_set_param(m, cst_param_index("gearbox.ring_radius"), 0.48);  ...
 *   cst_set_signal(m, CST_SIG_SLIP_SPEED, n, t, v, CST_INTERP_LINEAR);  (optional)
 *   cst_initialize(m, 0.0);
 *   cst_run(m, t_end, dt_out, rows, max_rows, &n_rows);
 *   cst_get_summary(m, &summary);
 *   cst_free(m);
 *
 * Every function that can fail returns 0 on success and a negative CST_E_*
 * code otherwise; cst_last_error() then describes what went wrong.
 */
#ifndef CSTSIM_H
#define CSTSIM_H

#ifndef CST_DECLARATIONS_ONLY /* set when the Python binding reads this header */
#include <math.h>
#include <stddef.h>
#endif

#ifdef __cplusplus
extern "C" {
#endif

#define CST_PI 3.14159265358979323846
#define CST_NODEF NAN /* "no default" */

/* Features a parameter is needed by (the needed_by column of the table). */
#define CST_NEED_GEAR 0x001        /* planetary gearbox kinematics */
#define CST_NEED_CLUTCH 0x002      /* clutch geometry */
#define CST_NEED_FRICTION 0x004    /* clutch torque from mu(T) and F_app */
#define CST_NEED_THERMAL 0x008     /* separator disc temperature */
#define CST_NEED_PRESSURE 0x010    /* pressure -> applied force */
#define CST_NEED_PRESSURE_PI 0x020 /* ring-speed PI acting on pressure */
#define CST_NEED_TORQUE_PI 0x040   /* ring-speed PI acting on clutch torque */
#define CST_NEED_RING_PI 0x080     /* ring-speed reference ramp */
#define CST_NEED_MOTOR_PI 0x100    /* motor speed PI */
#define CST_NEED_CONVEYOR 0x200    /* rigid conveyor load */
#define CST_NEED_TANH 0x400        /* tanh slip smoothing (Eq. 5.1 switch) */
#define CST_NEED_OIL 0x800         /* viscous drag from oil data (Eq. 4.7) */
#define CST_NEED_GROOVE 0x1000     /* groove-flow HTC (C15-C24) */
#define CST_NEED_STREAM 0x2000     /* a lube oil stream (stream limit, sump, pack oil, C9) */
#define CST_NEED_THREE_NODE 0x4000 /* three-node pack (C40-C46) */
#define CST_NEED_COOLER 0x8000     /* oil cooler (C33-C35) */
#define CST_NEED_FEED 0x10000      /* HTC delay from the feed volume (C7) */
#define CST_NEED_BELT 0x20000      /* belt data (load.model = belt) */
#define CST_NEED_INDUCTION 0x40000 /* induction motor data (motor.model = induction) */
#define CST_NEED_KLOSS 0x80000     /* the Kloss curve's data (induction, motor.curve = kloss) */

/* Rules for parameter values (the check column of the table). */
enum {
    CST_CHECK_ANY = 0,
    CST_CHECK_POSITIVE = 1,
    CST_CHECK_NONNEGATIVE = 2,
    CST_CHECK_COUNT = 3, /* a positive whole number */
    CST_CHECK_WORD = 4   /* in the table only: the code of one of the parameter's
                          * words; cst_param_check reports CST_CHECK_ENUM(n) */
};
#define CST_CHECK_ENUM(n) (100 + (n)) /* a whole number in 0 .. n-1 */

/* Whether a parameter may change during a run (the tunable column). */
enum { CST_FIXED = 0, CST_TUNABLE = 1 };

enum cst_param_id {
#define CST_PARAM(id, name, unit, def, need, check, tune, words, desc) CST_P_##id,
#include "cstsim_params.def"
#undef CST_PARAM
    CST_NUM_PARAMS
};

enum cst_signal_id {
#define CST_SIGNAL(id, name, unit, desc) CST_SIG_##id,
#include "cstsim_signals.def"
#undef CST_SIGNAL
    CST_NUM_SIGNALS
};

enum cst_batch_id {
#define CST_BATCH(id, name, unit, desc) CST_BATCH_##id,
#include "cstsim_batch.def"
#undef CST_BATCH
    CST_NUM_BATCH
};

enum cst_derived_id {
#define CST_DERIVED(id, name, unit, desc) CST_D_##id,
#include "cstsim_derived.def"
#undef CST_DERIVED
    CST_NUM_DERIVED
};

enum cst_output_id {
#define CST_OUTPUT(id, name, unit, desc) CST_OUT_##id,
#include "cstsim_outputs.def"
#undef CST_OUTPUT
    CST_NUM_OUTPUTS
};

enum cst_belt_output_id {
#define CST_BELT_OUTPUT(id, name, unit, desc) CST_BELT_##id,
#include "cstsim_belt.def"
#undef CST_BELT_OUTPUT
    CST_NUM_BELT_OUTPUTS
};

enum cst_belt_summary_id {
#define CST_BELT_SUMMARY(id, name, unit, desc) CST_BS_##id,
#include "cstsim_belt.def"
#undef CST_BELT_SUMMARY
    CST_NUM_BELT_SUMMARY
};

/* Codes of the enumerated parameters: the position of each word in the words
 * column of cstsim_params.def (cst_param_word), which these constants follow. */
enum { CST_LOCKUP_SWITCH = 0, CST_LOCKUP_STICK_SLIP = 1 };
enum { CST_KIN_GEARBOX = 0, CST_KIN_PRESCRIBED_SLIP = 1 };
enum {
    CST_CTRL_PRESCRIBED_TORQUE = 0,
    CST_CTRL_PRESCRIBED_FORCE = 1,
    CST_CTRL_TORQUE_PI = 2,
    CST_CTRL_PRESSURE_PI = 3,
    CST_CTRL_PRESSURE_COMMAND = 4
};
enum { CST_MOTOR_SPEED_SOURCE = 0, CST_MOTOR_PI = 1, CST_MOTOR_TORQUE = 2, CST_MOTOR_INDUCTION = 3 };
enum { CST_MOTOR_CURVE_KLOSS = 0, CST_MOTOR_CURVE_TABLE = 1 };
enum { CST_LOAD_TORQUE = 0, CST_LOAD_CONVEYOR = 1, CST_LOAD_BELT = 2 };
enum { CST_TAKEUP_GRAVITY = 0, CST_TAKEUP_FIXED = 1 };
enum { CST_DRIVE_HEAD = 0, CST_DRIVE_TAIL = 1, CST_DRIVE_CARRY = 2 };
enum { CST_HTC_MAP_RAW = 0, CST_HTC_MAP_EQUIVALENT = 1 };
enum { CST_HTC_THESIS = 0, CST_HTC_GROOVE_FLOW = 1 };
enum { CST_LIMIT_AUTO = 0, CST_LIMIT_ON = 1, CST_LIMIT_OFF = 2 };
enum { CST_PACK_LUMPED = 0, CST_PACK_THREE_NODE = 1 };
enum { CST_COOLANT_NONE = 0, CST_COOLANT_WATER = 1, CST_COOLANT_AIR = 2 };
enum { CST_COOLER_COUNTERFLOW = 0, CST_COOLER_CROSSFLOW = 1 };
enum { CST_INTERP_LINEAR = 0, CST_INTERP_PREVIOUS = 1 };
enum { CST_RAMP_LINEAR = 0, CST_RAMP_S_CURVE = 1 };

/* Error codes. */
enum {
    CST_OK = 0,
    CST_E_PARAM = -1,   /* invalid or missing parameter */
    CST_E_STATE = -2,   /* call at the wrong time (e.g. run before initialize) */
    CST_E_SOLVER = -3,  /* step size underflow or too many steps */
    CST_E_NONFINITE = -4, /* NaN or inf in the state */
    CST_E_MEMORY = -5,
    CST_E_RANGE = -6,   /* index out of range, buffer too small */
    CST_E_STOPPED = -7, /* stopped on request (cst_request_stop), e.g. by Ctrl-C */
    CST_E_PIECE = -8    /* cst_run_piece: the piece's rows are not cst_run's (see there) */
};
/* Limits of physical plausibility, in the SI units the core works in: a
 * parameter or input whose magnitude lies beyond CST_PLAUSIBLE_MAX, or a
 * parameter nonzero below CST_PLAUSIBLE_MIN, is refused (the largest value of
 * any shipped parameter set is 7e6 Pa, the smallest 7e-5); times beyond
 * CST_TIME_LIMIT s (317 years; the time still resolves 2e-6 s there) too. */
#define CST_PLAUSIBLE_MAX 1e12
#define CST_PLAUSIBLE_MIN 1e-30
#define CST_TIME_LIMIT 1e10

/* Kinds of entries in the event log. */
enum {
    CST_EV_LOCKUP = 1,      /* clutch starts holding the ring */
    CST_EV_BREAKAWAY = 2,   /* ring starts slipping again */
    CST_EV_CARRIER_START = 3, /* conveyor breaks away */
    CST_EV_CARRIER_STOP = 4,  /* conveyor sticks */
    CST_EV_SATURATION = 5,  /* a controller output reaches a limit */
    CST_EV_DESATURATION = 6,
    CST_EV_ENGAGE = 7,      /* piston force passes the return spring */
    CST_EV_DISENGAGE = 8,
    CST_EV_HTC_RISE = 9,    /* HTC lag switches between rise and fall */
    CST_EV_HTC_FALL = 10,
    CST_EV_TIME = 11,       /* time breakpoint (input table, ramp) */
    CST_EV_CARRIER_BACK = 12 /* conveyor starts to run backwards */
};

typedef struct cst_model cst_model;

typedef struct cst_stats {
    long steps;           /* accepted steps */
    long rejected;        /* rejected steps (error test) */
    long rhs_evals;       /* right-hand side evaluations */
    long jac_evals;       /* Jacobian evaluations */
    long lu_decomps;      /* LU factorisations */
    long events;          /* state events located */
    long time_events;     /* time breakpoints stepped to */
    double wall_time;     /* seconds spent in cst_run / cst_advance */
} cst_stats;

typedef struct cst_summary {
    double peak_disc_temperature; /* degC */
    double time_of_peak;          /* s */
    double lockup_time;           /* s of first lockup, NaN if none */
    double breakaway_time;        /* s the conveyor first moves forward, NaN if none */
    double clutch_heat;           /* J */
    double cooling_heat;          /* J, all separator discs */
    double stored_heat;           /* J, N_sep * M_SD * C_p * (T_end - T_0), and with the
                                   * cooling options the discs', pack oil's and sump's (C37) */
    double input_work;            /* J */
    double load_work;             /* J */
    double kinetic_energy_start;  /* J */
    double kinetic_energy_end;    /* J */
    double t_start;
    double t_end;
    /* Counted per accepted step from the modes (exact to the located
     * switches), over the whole run: */
    double slip_duration;     /* s the ring slipped (was not held by the clutch) */
    double htc_edge_duration; /* s of those with the HTC table read at or beyond the
                               * last force or speed of its grid, where it holds its
                               * edge values (0 with a constant HTC) */
    double peak_at_htc_edge;  /* 1 if the peak temperature was reached so, else 0
                               * (a double, as every field: no padding) */
    /* cooling (docs/model.md, Cooling); peaks since the start or cst_reset_peaks */
    double peak_outlet_temperature; /* degC, at the ends of accepted steps; NaN without a
                                     * lube flow */
    double peak_sump_temperature;   /* degC, likewise; NaN without a sump */
    double cooler_heat;             /* J */
    double case_heat;               /* J */
    double reservoir_heat;          /* J into the constant-temperature oil (no sump) */
    double oxidation_index;         /* h at the reference temperature (C51) */
    double time_above_limit;        /* s (C52) */
    double degree_seconds_above_limit; /* K s (C52) */
    double peak_motor_current; /* A, at the ends of accepted steps; NaN without a current
                                * estimate (motor.model = induction, motor.rated_current) */
    double mesh_heat;          /* J the meshes and bearings dissipated (C39; 0 without
                                * gearbox.mesh_loss) */
} cst_summary;

/* --- lifetime ----------------------------------------------------------- */
cst_model *cst_create(void);
void cst_free(cst_model *m);
/* Copy parameters, tables and signals (not the run state) into a new model. */
cst_model *cst_clone_setup(const cst_model *m);

/* --- parameter table ---------------------------------------------------- */
int cst_param_count(void);
const char *cst_param_name(int id);
const char *cst_param_unit(int id);
const char *cst_param_description(int id);
double cst_param_default(int id);
int cst_param_needed_by(int id);
int cst_param_check(int id);
int cst_param_index(const char *name); /* -1 if unknown */
/* The words of an enumerated parameter: how many (0 if it is not one), the
 * word of code k (NULL if out of range), and the code of a word (-1 if it is
 * none of them). */
int cst_param_word_count(int id);
const char *cst_param_word(int id, int k);
int cst_param_word_code(int id, const char *word);

int cst_signal_count(void);
const char *cst_signal_name(int id);
const char *cst_signal_unit(int id);
int cst_output_count(void);
const char *cst_output_name(int id);
const char *cst_output_unit(int id);
const char *cst_output_description(int id);
/* Quantities derived from the parameters (cstsim_derived.def). */
int cst_derived_count(void);
const char *cst_derived_name(int id);
const char *cst_derived_unit(int id);
const char *cst_derived_description(int id);

/* --- setup -------------------------------------------------------------- */
int cst_set_param(cst_model *m, int id, double value);
double cst_get_param(const cst_model *m, int id);
/* HTC table: values[i * n_speed + j] at force[i] (N) and slip speed[j]
 * (rad/s), both strictly increasing.  n_force = 0 removes the table.  A
 * refused table (and a refused signal below) leaves the previous one. */
int cst_set_htc_table(cst_model *m, int n_force, const double *force, int n_speed,
                      const double *speed, const double *values);
/* The induction motor's torque-speed curve as n points (used with motor.curve =
 * table): slips s = 1 - omega / omega_sync strictly increasing from 0 (synchronous
 * speed; a curve beginning above it gets the point (0, 0)) to at least 1
 * (standstill) and at most 2, torques [N m] 0 at s = 0 and > 0 beyond it, rising
 * to their largest (the breakdown torque) and free after it, and optionally line
 * currents [A] > 0 (NULL: none; with currents the first point is s = 0).  The
 * core interpolates them with monotone piecewise cubics, holds the last point's
 * values beyond it and takes the torque as odd, the current as even in s
 * (docs/model.md section 13).  n = 0 removes the curve; a refused one leaves the
 * previous one, and the message names the point ("motor.curve: point k, torque:
 * ...", k counting from 1). */
int cst_set_motor_curve(cst_model *m, int n, const double *slip, const double *torque,
                        const double *current);
/* Time table of a signal: non-decreasing t (a repeated time is a jump).
 * n = 0 removes the signal. */
int cst_set_signal(cst_model *m, int signal, int n, const double *t, const double *v,
                   int interpolation);
/* Relative tolerance, largest step (0 = none) and fixed step (0 = adaptive). */
int cst_set_solver(cst_model *m, double rtol, double max_step, double fixed_step);
/* The most steps one call of cst_run, cst_advance or a batch run may take
 * (>= 1; CST_STEP_BUDGET_DEFAULT unless set).  A run that would need more
 * stops with CST_E_SOLVER and a message naming the time, the step and the
 * reason, at once when a fixed or largest step already implies it. */
#define CST_STEP_BUDGET_DEFAULT 1e7
int cst_set_step_budget(cst_model *m, double max_steps);
/* How the solver gets the Jacobian: CST_JACOBIAN_AUTO, analytically where the
 * configuration allows (one drive, a rigid load, the thesis's heat transfer;
 * docs/numerics.md), else by finite differences; or
 * CST_JACOBIAN_DIFFERENCES always.  Whether a run uses the analytic one:
 * cst_jacobian_is_analytic, after cst_initialize. */
enum { CST_JACOBIAN_AUTO = 0, CST_JACOBIAN_DIFFERENCES = 1 };
int cst_set_jacobian(cst_model *m, int how);
int cst_jacobian_is_analytic(const cst_model *m);
/* Ask every run of the process to stop: the solvers check it at each step
 * and return CST_E_STOPPED; a batch stops after the run it is in.  Safe to
 * call from a signal handler or another thread.  Holds until cleared. */
void cst_request_stop(void);
void cst_clear_stop(void);
int cst_stop_requested(void);
/* CST_NEED_* features the current settings use (which parameters are needed). */
int cst_features(const cst_model *m);
/* Check the setup without initialising.  Writes one line per problem,
 * "dotted.name<TAB>reason", into buf (truncated to size) and returns the
 * number of problems.  With CST_VALIDATE_VALUES_ONLY, only the values that
 * are set are checked (not whether the configuration has all it needs). */
enum { CST_VALIDATE_VALUES_ONLY = 1 };
int cst_validate(const cst_model *m, int flags, char *buf, int size);

/* The rule of one parameter's value alone (sign, whole number, enumeration,
 * and a magnitude within CST_PLAUSIBLE_MIN..CST_PLAUSIBLE_MAX unless zero), as
 * cst_validate words it; the rules between parameters are left to
 * cst_validate.  NaN passes (it means "not set"). */
int cst_check_value(int id, double value, char *buf, int size);

/* Validate, lay out the state vector, set the initial state at time t0. */
int cst_initialize(cst_model *m, double t0);

/* --- running ------------------------------------------------------------ */
/* Integrate from the current time to t_end, writing rows of CST_NUM_OUTPUTS
 * values every dt_out seconds (first row at the current time, last at t_end)
 * into rows[max_rows * CST_NUM_OUTPUTS]. */
int cst_run(cst_model *m, double t_end, double dt_out, double *rows, int max_rows,
            int *n_rows);
/* cst_run in pieces, for a caller that takes the rows as they come (the replay
 * of a long log keeps a few channels of each): the rows of one cst_run, bit for
 * bit.  cst_run_begin is cst_run's setup (the same arguments but n_rows; the
 * first row is written).  Each cst_run_piece integrates on to the first time
 * breakpoint at or after t_until (an input table's time, where the solver stops
 * in any case) or to t_end, and sets n_rows to the rows written so far, which
 * stay as they are; the piece that reaches t_end writes the last row and ends
 * the run (done = 1), as does a failed one.  Each piece is one call for the step
 * budget.  CST_E_PIECE: the piece ended at a breakpoint that one cst_run skips
 * (its last step began within the breakpoints' rounding before it, e.g. at a
 * state event), so the rows would no longer be cst_run's: initialise again and
 * run in one piece.  cst_run_end ends a run in pieces where it is: the buffer
 * is written no more (a caller that stops reading, or whose buffer goes). */
int cst_run_begin(cst_model *m, double t_end, double dt_out, double *rows, int max_rows);
int cst_run_piece(cst_model *m, double t_until, int *n_rows, int *done);
void cst_run_end(cst_model *m);
/* Integrate to exactly t_target and stop there (co-simulation). */
int cst_advance(cst_model *m, double t_target);
/* Continuous state: count, current values, and the derivative at any (t, y)
 * in the current discrete mode (for Model Exchange and for testing). */
int cst_state_count(const cst_model *m);
int cst_get_state(const cst_model *m, double *y);
int cst_eval_derivatives(cst_model *m, double t, const double *y, double *dydt);
/* The analytic Jacobian df/dy at (t, y) in the current modes into jac (n x n,
 * row i at jac[i n]); CST_E_STATE where the configuration has none
 * (cst_jacobian_is_analytic). */
int cst_eval_jacobian(cst_model *m, double t, const double *y, double *jac);
/* --- Model Exchange, co-simulation inputs, tunable parameters -------------- */
/* Event functions, >= 0 while each discrete mode is consistent; a sign change
 * to < 0 is an event (lockup, breakaway, controller limits, ...). */
int cst_event_indicator_count(void);
int cst_get_event_indicators(cst_model *m, double *g);
/* dy/dt at the current time and state, in the current modes. */
int cst_get_derivatives(cst_model *m, double *dydt);
int cst_set_time(cst_model *m, double t);
/* Name of state i (a belt state's is valid until the next call on the model), and the
 * nominal magnitude of every state. */
const char *cst_state_name(const cst_model *m, int i);
int cst_get_state_nominals(const cst_model *m, double *nominal);
int cst_set_state(cst_model *m, const double *y);
/* Next time breakpoint after the current time (INFINITY if none). */
double cst_next_time_event(cst_model *m);
/* An integrator step ended at the current time and state (HTC history, peak). */
int cst_completed_step(cst_model *m);
/* Event mode: switch the modes whose events occurred, pass a reached time
 * breakpoint; *state_changed tells whether the state was reset. */
int cst_update_discrete(cst_model *m, int *state_changed);
/* A constant input value, written in place (no allocation after the first
 * call).  During a run a change is a discontinuity at the current time (the
 * modes follow it), unless flags has CST_INPUT_SMOOTH: the value is then a
 * point of a continuous input trajectory, as an importer sets it in Model
 * Exchange's continuous-time mode. */
enum { CST_INPUT_SMOOTH = 1 };
int cst_set_input(cst_model *m, int signal, double value, int flags);
/* Whether the model's current configuration (enumerations, given values)
 * uses a parameter at all. */
int cst_param_used(const cst_model *m, int id);
/* Whether a parameter may change during a run (its tunable column), and
 * changing it. */
int cst_param_tunable(int id);
int cst_tune_param(cst_model *m, int id, double value);

/* --- whole-model state (FMU get/set/serialise state) ------------------------ */
/* Bytes needed to save the model (setup and run state). */
size_t cst_state_size(const cst_model *m);
int cst_state_save(const cst_model *m, void *buf, size_t size);
/* Replace the model's setup and run state with a saved one.  Every count and
 * number of the saved state is checked; a refused state leaves the model as
 * it was. */
int cst_state_restore(cst_model *m, const void *buf, size_t size);

/* Time the HTC table was first read at or beyond the last force or speed of
 * its grid while the clutch slipped (the HTC is held at the edge values
 * there); NaN if it never was, or the HTC is a constant.  For how long, and
 * whether at the peak: cst_summary. */
double cst_htc_edge_time(const cst_model *m);

/* The derived quantities of cstsim_derived.def, out[CST_NUM_DERIVED], as the
 * run uses them (NaN where the configuration does not use one).  Valid after
 * cst_initialize; CST_E_STATE before. */
int cst_get_derived(const cst_model *m, double *out);

/* Outputs at the current time. */
int cst_get_outputs(const cst_model *m, double *out);
double cst_get_time(const cst_model *m);
int cst_get_stats(const cst_model *m, cst_stats *stats);
int cst_get_summary(const cst_model *m, cst_summary *summary);
/* Restart the summary's peaks (separator, oil outlet, sump) at the current time
 * and state. */
int cst_reset_peaks(cst_model *m);

/* Repeated starts (a duty, docs/model.md, Cooling): the thermal states that one
 * start hands to the next, in this order: the separators' temperature, the HTC
 * lag, the friction-disc cores', the pack oil's and the sump's [degC, W/(m^2 K),
 * degC, degC, degC].  cst_set_carry keeps x for every later cst_initialize,
 * which then starts the mechanics as usual and these states at x (a NaN entry,
 * or a state the configuration does not have, keeps its usual initial value;
 * x = NULL clears it).  cst_get_carry gives the current values, NaN for the
 * states the configuration does not have. */
enum { CST_CARRY_COUNT = 5 };
int cst_set_carry(cst_model *m, const double *x);
int cst_get_carry(const cst_model *m, double *x);
int cst_event_count(const cst_model *m);
int cst_event_get(const cst_model *m, int i, double *time, int *kind);
const char *cst_last_error(const cst_model *m);

/* --- batches -------------------------------------------------------------- */
int cst_batch_count(void);
const char *cst_batch_name(int id);
const char *cst_batch_unit(int id);
/* A finished run's results as a batch row has them (cstsim_batch.def), into
 * out[CST_NUM_BATCH]: of a master, or of a follower drive (its own clutch and
 * thermal model, its pulley's slip margin; NaN for the belt's own tensions). */
int cst_batch_results(const cst_model *m, double *out);
/* A batch: n_runs variants of the set-up model tmpl (left unchanged), run one
 * after the other in the calling thread.  Run r sets parameter param_ids[j]
 * to values[r * n_vary + j] for j < n_vary, initialises at t0 and runs to
 * t_end. */
typedef struct cst_batch_spec {
    /* what is run */
    const cst_model *tmpl;
    double t0, t_end;
    int n_runs;
    int n_vary;              /* parameters varied per run */
    const int *param_ids;    /* [n_vary] */
    const double *values;    /* [n_runs * n_vary], one row per run */
    /* what comes back */
    double *results;         /* [n_runs * CST_NUM_BATCH]: per-run results
                              * (cstsim_batch.def), NaN if the run failed */
    int *status;             /* [n_runs]: 0, or the CST_E_* code of the failure */
    char *errors;            /* [n_runs * err_stride]: the failure's message, or
                              * NULL for none */
    int err_stride;
    /* sampled outputs, if n_series > 0: output series_ids[c] at
     * t0 + i (t_end - t0) / (n_samples - 1) in
     * series[(r * n_samples + i) * n_series + c], n_samples >= 2 */
    int n_series;
    const int *series_ids;   /* [n_series] */
    int n_samples;
    double *series;          /* [n_runs * n_samples * n_series] */
    volatile long *progress; /* incremented after every run, if not NULL */
} cst_batch_spec;

/* Returns the number of failed runs, or a negative CST_E_* code if the batch
 * itself could not run (a NULL or inconsistent spec, ids out of range, no
 * memory) or was stopped (CST_E_STOPPED: the runs after the stopped one are
 * not run).  Several batches may run in parallel threads, on one template. */
int cst_batch_run(const cst_batch_spec *spec);

/* --- replay of plant logs (thesis Ch. 7) ----------------------------------- */
/* Speeds of sun, carrier and ring (thesis signs) from the measured motor speed
 * and output speed (both positive forward): Eqs. 3.2 and 6.1. */
int cst_replay_kinematics(const cst_model *m, int n, const double *motor_speed,
                          const double *output_speed, double *omega_sun, double *omega_carrier,
                          double *omega_ring);
/* From the measured input power: tau_in = P_in / omega_in - bias (Eqs. 7.4,
 * 7.5; bias may be NULL) and the clutch and load torques of a steadily running
 * gearbox (Eqs. 7.1-7.3); with ring_accel (dw_R/dt, may be NULL) the clutch
 * torque also carries -J_R dw_R/dt (Eq. 3.8). */
int cst_replay_torques(const cst_model *m, int n, const double *input_power,
                       const double *motor_speed, const double *bias, const double *ring_accel,
                       double *tau_in, double *tau_clutch, double *tau_load);
/* tau_visc,max at the input (Eqs. 7.6, 7.7): the open clutch's drag at the
 * largest ring speed, reflected to the motor; NaN if the gearbox is unset. */
double cst_replay_viscous_input_torque(const cst_model *m);

/* --- the belt (load.model = belt; cstsim_belt.def) ------------------------ */
int cst_belt_output_count(void);
const char *cst_belt_output_name(int id);
const char *cst_belt_output_unit(int id);
const char *cst_belt_output_description(int id);
int cst_belt_summary_count(void);
const char *cst_belt_summary_name(int id);
const char *cst_belt_summary_unit(int id);
const char *cst_belt_summary_description(int id);
/* Elements of the elastic belt's loop, 2 belt.elements (0 for a rigid belt or
 * no belt), after cst_initialize.  A belt row holds CST_NUM_BELT_OUTPUTS
 * channels, then the tension of each element and the speed of each node. */
int cst_belt_profile_size(const cst_model *m);
/* Positions along the loop in travel direction from the drive pulley [m]:
 * of the elements' midpoints and of the nodes (profile_size each). */
int cst_belt_positions(const cst_model *m, double *elements, double *nodes);
/* A buffer for one belt row per output row of the next cst_run (rows of
 * CST_NUM_BELT_OUTPUTS + 2 profile_size values; max_rows as cst_run's), or
 * NULL for none; the buffer is forgotten when cst_run returns. */
int cst_belt_set_rows(cst_model *m, double *rows, int max_rows);
/* The belt's summary since cst_initialize, out[CST_NUM_BELT_SUMMARY]. */
int cst_belt_get_summary(const cst_model *m, double *out);
/* The belt channels at the current time, out[CST_NUM_BELT_OUTPUTS + 2 profile_size]. */
int cst_belt_get_outputs(const cst_model *m, double *out);
/* The belt channels alone at the current time, out[CST_NUM_BELT_OUTPUTS] (CST_E_STATE
 * without a belt). */
int cst_belt_get_channels(const cst_model *m, double *out);
/* Structure of the solver's iteration matrix, all -1 where it is dense (every
 * model without an elastic belt): the states 0 .. border-1 are a dense border,
 * the next ones a band of lower and upper bandwidth; the border's rows reach
 * the first `coupling` band states, and only the first `coupling` band rows
 * depend on the border. */
int cst_jacobian_structure(const cst_model *m, int *border, int *coupling, int *lower,
                           int *upper);

/* --- several drives on one elastic belt (docs/model.md section 14) -------
 * The model m is the master: its drive sits on the head pulley and closes the
 * ring-speed loop.  cst_add_drive attaches another model, set up with its own
 * parameters (its own gearbox, clutch, thermal model, valve and motor), as a
 * follower at its drive.position (tail): it turns the tail pulley of m's belt
 * and its clutch tracks drive.share of m's carrier torque.  The follower is
 * the caller's and must outlive m's use of it; cst_initialize(m) initialises
 * both, cst_run(m) runs both, and the follower's own cst_get_summary,
 * cst_get_outputs, cst_event_count and cst_event_get give its results.  At
 * most CST_MAX_DRIVES - 1 followers; no saved states or model exchange. */
enum { CST_MAX_DRIVES = 4 };
int cst_add_drive(cst_model *m, cst_model *follower);
/* Output rows (CST_NUM_OUTPUTS each, max_rows as cst_run's) the follower
 * writes in its master's next cst_run, or NULL for none; forgotten when that
 * run returns. */
int cst_drive_set_rows(cst_model *follower, double *rows, int max_rows);

/* The ring-speed reference of the start (docs/model.md section 6) at time t [s], for a
 * free ring speed w_free [rad/s]: the core's own ramp (controller.ramp_start,
 * ramp_time, pretension_speed, pretension_time, ramp_shape CST_RAMP_*), as a run
 * evaluates it. */
double cst_ring_speed_reference(double w_free, double ramp_start, double ramp_time,
                                double pretension_speed, double pretension_time, int shape,
                                double t);
/* --- component functions, for direct use and testing -------------------- */
/* Planetary stage, Eq. 3.9: accelerations [dw_S, dw_C, dw_R] and mesh force F
 * for inertias J[3], radii r_S and r_R and torques tau = [sun, load, clutch]. */
int cst_gearbox_accelerations(const double J[3], double r_sun, double r_ring,
                              const double tau[3], double out[4]);
/* The same with mesh and bearing losses (C39): the sun's lever K_S (1 +
 * mesh_loss) in its own equation while it drives the meshes at speed w_sun
 * (K_S F w_sun > 0); out[4] is the power they dissipate [W]. */
int cst_gearbox_lossy_accelerations(const double J[3], double r_sun, double r_ring,
                                    const double tau[3], double mesh_loss, double w_sun,
                                    double out[5]);
/* Eq. 4.5 */
double cst_effective_radius(double outer_radius, double inner_radius);
/* The groove-flow HTC of docs/model.md (Cooling, C15-C24) with the model's
 * parameters (an initialised model with grooves), for one face's oil mass
 * flow mdot_face [kg/s] (NaN: rho(T_in) Q / N_f), the drivers |omega_slip|
 * [rad/s] and F_app [N], the separator at T_sd and the pack inlet at T_in
 * [degC]: out = {C_g h_g on the grooves, h_r, h on A_clutch before the stream
 * limit, Re, h_eff after it (C29b)} [W/(m^2 K), -]. */
int cst_groove_flow_htc(const cst_model *m, double mdot_face, double w_slip, double F_app,
                        double T_sd, double T_in, double out[5]);
/* (C4): the share of frictional heat entering the separators, e_s/(e_s + e_l),
 * e = sqrt(k rho c) of the steel and of the lining */
double cst_effusivity_split(double k_steel, double rho_steel, double c_steel, double k_lining,
                            double rho_lining, double c_lining);
/* Eq. 4.7 with Eq. 4.8 */
double cst_viscous_drag_from_oil(double friction_surfaces, double kinematic_viscosity,
                                 double oil_density, double outer_radius,
                                 double inner_radius, double plate_clearance);

#ifdef __cplusplus
}
#endif
#endif

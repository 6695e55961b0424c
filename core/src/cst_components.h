/*
 * The physical components of the CST model, one file each:
 *
 *   gearbox.c   input gear pair and planetary stage (thesis Ch. 3, Eqs. 3.1-3.9)
 *   clutch.c    wet clutch torque (Eqs. 4.1-4.8, 5.1)
 *   htc.c       HTC table with its grid cells, and the history behind its delay
 *   thermal.c   separator disc heat balance (Eqs. 4.9-4.14), heat split, the
 *               three-node pack and the damage indices (C1-C5, C40-C52)
 *   oil.c       the oil's properties against temperature (C10-C14)
 *   groove.c    the groove-flow HTC and the oil stream's limit (C15-C27, C43-C44)
 *   sump.c      the sump and the oil cooler (C31-C36)
 *   control.c   PI controllers, ring-speed reference, valve sequence, actuator (Ch. 5)
 *   motor.c     the motor's speed controller, the induction motor's curve
 *   load.c      the load on the carrier: a rigid conveyor with breakaway
 *   signal.c    time tables of the inputs
 *
 * Each takes the quantities it needs (a small struct of its constants where
 * there are several), never the model: cst_model.h and model.c wire them
 * together.  Units are SI, temperatures in degC, speeds in rad/s.
 */
#ifndef CST_COMPONENTS_H
#define CST_COMPONENTS_H

#include "cstsim.h"

/* min and max that compile to single instructions (fmin/fmax are library
 * calls for their NaN rules, which the model never needs) */
static inline double dmin(double a, double b)
{
    return a < b ? a : b;
}
static inline double dmax(double a, double b)
{
    return a > b ? a : b;
}

/* The interval of an increasing grid x[0 .. n-1] (n >= 2) that holds v: the k with
 * x[k] <= v < x[k + 1], by bisection (k = 0 below x[1], n - 2 from x[n - 2] on). */
static inline int grid_interval(const double *x, int n, double v)
{
    int lo = 0, hi = n - 1;
    while (hi - lo > 1) {
        const int mid = (lo + hi) / 2;
        if (x[mid] <= v)
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

/* ---------------------------------------------------------------- gearbox */
/* Planetary stage of Eq. 3.9 with some bodies' accelerations prescribed.
 * Bodies are ordered sun, carrier, ring.  For a free body the torque tau[i] is
 * given and the acceleration a[i] is computed; for a fixed body (fixed[i] != 0)
 * the acceleration a[i] is given and the torque tau[i] is computed (the
 * reaction needed to impose it).  Returns 0, or -1 if no body is free. */
typedef struct gearbox {
    double J[3], K[3], inv_J[3], K_over_J[3], K2_over_J[3];
    double loss; /* zeta of the mesh and bearing losses (C39); 0: none */
} gearbox;

void gearbox_setup(gearbox *g, const double J[3], double r_sun, double r_ring, double mesh_loss);
/* w_sun: the sun's speed, for the losses (0: none, as for an impulse) */
int gearbox_solve(const gearbox *g, const int fixed[3], double tau[3], double a[3], double w_sun,
                  double *F);
double gearbox_mesh_loss(const gearbox *g, double F, double w_sun);
double gearbox_kinetic_energy(const gearbox *g, double w_sun, double w_carrier, double w_ring);
double gearbox_ring_speed(double alpha, double w_sun, double w_carrier);
double gearbox_carrier_speed_ring_held(double alpha, double w_sun);
double gearbox_ring_speed_carrier_held(double alpha, double w_sun);
double gearbox_free_ring_speed(double alpha, double n12, double w_input);
double gearbox_sun_speed(double n12, double w_input);
double gearbox_input_speed(double n12, double w_sun);
double gearbox_sun_torque(double n12, double tau_input);
double gearbox_input_torque(double n12, double tau_sun);

/* ----------------------------------------------------------------- clutch */
/* The constants of the clutch torque law, from the parameters. */
typedef struct clutch_law {
    double R_e;    /* effective radius, Eq. 4.5 [m] */
    double arm;    /* R_e N_f, 0 where the friction law is not used [m] */
    double beta_v; /* viscous drag coefficient of Eq. 4.7 [N m s] */
    double gamma;  /* slip speed scale of tanh(omega_slip / gamma) [rad/s] */
    int lockup;    /* CST_LOCKUP_*: tanh switch or stick-slip */
} clutch_law;

double clutch_friction(double slope, double offset, double temperature);
double clutch_applied_force(double piston_area, double pressure, double spring_force);
double clutch_friction_area(double outer_radius, double inner_radius);
double clutch_capacity(const clutch_law *c, double mu, double F_app);
double clutch_slip_torque(const clutch_law *c, double capacity, double w_slip, int backward);
double clutch_force_for_torque(const clutch_law *c, double mu, double torque);
double clutch_hold_margin(double capacity, double torque);

/* -------------------------------------------------------------------- htc */
typedef struct htc_table {
    int nf, nn;
    double *force, *speed, *values; /* values[i * nn + j] */
} htc_table;

/* The grid cell is a discrete mode of the model (its edges are kinks of the
 * bilinear map): the cell of v on an axis, the margin to its edges (>= 0
 * inside), whether it lies at (or beyond) the axis's last value, and the
 * interpolation within a given cell. */
int htc_cell(const double *x, int n, double v);
double htc_cell_margin(const double *x, int n, int cell, double v);
int htc_cell_at_edge(int n, int cell);
double htc_table_eval_cell(const htc_table *tab, int cf, int cn, double force, double speed);

/* History of the undelayed HTC, for the transport delay (method of steps). */
typedef struct htc_history {
    int cap, start, count;
    double *t, *v;
    double min_spacing;
    /* the sample history_eval found last, where its next search starts (the
     * queries of a step lie close together); behind a pointer, so that a const
     * history updates it, and a hint only: any value, or none (NULL), gives
     * the same results */
    int *hunt;
} htc_history;

void history_reset(htc_history *h, double min_spacing);
/* Whether history_append would keep a sample at t (spaced from the last, or forced). */
int history_wants(const htc_history *h, double t, int force);
/* Append a sample; force = 1 appends even if closer than min_spacing.
 * Drops samples older than oldest_needed.  Returns -1 if the buffer is full. */
int history_append(htc_history *h, double t, double v, double oldest_needed, int force);
/* Value at time t; at a jump, the right-hand value if right != 0. */
double history_eval(const htc_history *h, double t, int right);

/* ---------------------------------------------------------------- thermal */
/* The separator disc of the lumped heat balance. */
typedef struct disc_thermal {
    double area;          /* friction area of one face A_clutch, Eq. 4.18 [m^2] */
    double heat_capacity; /* M_SD C_p,SD, Eqs. 4.13-4.14 [J/K] */
    double discs;         /* N_sep, the separator discs sharing the heat */
    double faces;         /* n_c, cooled faces per separator (C1), 1 in the thesis */
    double phi;           /* share of the friction heat into the separators (C3) */
} disc_thermal;

/* The lube oil (C10-C13): values at T_ref, slopes, Walther's A and B. */
typedef struct oil_props {
    double nu_ref, rho_ref, T_ref, beta, cp_ref, cp_slope, k_ref, k_slope;
    int walther; /* nu_100 given: nu(T) by (C13), else nu_ref */
    double wA, wB;
} oil_props;

void oil_setup(oil_props *o, double nu_ref, double rho_ref, double T_ref, double nu_100,
               double beta, double cp_ref, double cp_slope, double k_ref, double k_slope);
double oil_density(const oil_props *o, double T);
double oil_viscosity(const oil_props *o, double T);
double oil_heat_capacity(const oil_props *o, double T);
double oil_conductivity(const oil_props *o, double T);
double oil_prandtl(const oil_props *o, double T);
double oil_enthalpy(const oil_props *o, double T);
double oil_temperature_rise(const oil_props *o, double T, double dh);
/* The properties at one temperature, computed once for every law that needs them. */
typedef struct oil_point {
    double T, rho, nu, cp, k, pr; /* [degC, kg/m^3, m^2/s, J/(kg K), W/(m K), -] */
} oil_point;
void oil_point_at(const oil_props *o, double T, oil_point *p);

/* The grooves of one friction face and the coefficients of the groove-flow
 * HTC (C15-C24). */
typedef struct groove_law {
    double count, width, depth, length; /* N_g, w, d, L [-, m, m, m] */
    double dh, phi_g;   /* hydraulic diameter (C16) [m], groove share of the face (C17) */
    double area;        /* A_clutch [m^2] */
    double cg, cr, n;   /* C_g, C_r, blend exponent */
    int has_pref;       /* the pressure factor (C24) applies */
    double p_ref;       /* [Pa] */
    double scale;       /* thermal.htc_scale */
} groove_law;

double groove_turbulent_weight(double re);
double groove_htc_at(const groove_law *g, const oil_point *b, const oil_point *w, double mdot_ch,
                     double *re);
double groove_slip_factor(const groove_law *g, const oil_point *f);
double groove_htc(const groove_law *g, const oil_props *o, double mdot_ch, double T_b,
                  double T_w, double *re);
double groove_slip_htc(const groove_law *g, const oil_props *o, double w_slip, double T_f);
double groove_pressure_factor(const groove_law *g, double F_app);
double groove_combine(const groove_law *g, double h_g, double h_r, double F_app);
double stream_eps_over_ntu(double ntu);
double stream_face_heat(double h, double area, double c_ch, double T_w, double T_in, double *eps);
void stream_two_walls(const oil_props *o, double mdot_ch, double ua_s, double ua_d, double T_s,
                      double T_d, double T_in, double *q_s, double *q_d, double *eps);

/* The oil cooler (C33-C35). */
typedef struct cooler_law {
    double ua;        /* [W/K] */
    double c_coolant; /* coolant capacity rate mdot_c c_c [W/K] */
    double T_in;      /* coolant inlet [degC] */
    int crossflow;
} cooler_law;

double cooler_counterflow(double ntu, double cr);
double cooler_crossflow(double ntu, double cr);
double cooler_duty(const cooler_law *c, double c_oil, double T_s);
double sump_temperature_rate(double q_stream, double q_cooler, double q_case, double m_cp);

/* The friction-disc node of the three-node pack (C40-C42). */
typedef struct disc_node {
    double heat_capacity; /* C_d of all friction discs (C40) [J/K] */
    double g_land;        /* conduction through the lining's lands, per face (C41) [W/K] */
    double r_bottom;      /* lining under a groove, (delta_l - d)/k_l (C42) [m^2 K/W] */
    double area_g;        /* groove footprint of one face A_g (C17) [m^2] */
    double faces;         /* N_f */
} disc_node;

/* What the HTC is read from (Eq. 4.11), and where the table is read
 * (docs/model.md section 8). */
typedef struct htc_source {
    const htc_table *table; /* NULL: the constant */
    double constant;        /* [W/(m^2 K)] */
    double scale;           /* multiplier on either */
    int equivalent;         /* CST_HTC_MAP_EQUIVALENT: at the reference clutch's */
    double area, R_e;       /* this clutch's friction area [m^2] and effective radius [m] */
    double ref_area, ref_radius; /* the same of the clutch the table was measured on */
} htc_source;

enum { LAG_RISE = 0, LAG_FALL = 1 };

double thermal_heat_capacity(double density, double area, double thickness,
                             double specific_heat);
double thermal_htc_now(const htc_source *src, int cell_f, int cell_n, double F_app,
                       double w_slip, double *force, double *speed);
double thermal_htc_delayed(const htc_history *h, double delay, double t, double anchor);
double thermal_htc_lag_rate(double h_in, double h, int mode, double rise_time,
                            double fall_time);
double thermal_htc_lag_event(int mode, double h_in, double h);
double thermal_face_heat(double htc, double area, double T, double T_in);
double thermal_temperature_rate(const disc_thermal *d, double clutch_power, double q_face,
                                double *removed);
double thermal_effusivity_split(double k_s, double rho_s, double c_s, double k_l,
                                double rho_l, double c_l);
void thermal_three_node_rates(const disc_thermal *d, const disc_node *dn, double clutch_power,
                              double q_s, double q_d, double T_s, double T_d, double *dT_s,
                              double *dT_d);
double thermal_oxidation_rate(double T, double T_ox, double doubling);
double thermal_excess(double T, double T_lim);

/* -------------------------------------------------------------- PI control */
enum { PI_FREE = 0, PI_HIGH = 1, PI_LOW = 2 };
/* Gains and output limits of a PI. */
typedef struct pi_gains {
    double kp, ki, lo, hi;
} pi_gains;
/* Limited output of a PI in the given saturation mode. */
double pi_output(double raw, double lo, double hi, int mode);
/* Event function: >= 0 while the mode is consistent with the raw output. */
double pi_event(double raw, double lo, double hi, int mode);
/* Mode after the event function of `mode` reached zero. */
int pi_switch(double raw, double lo, double hi, int mode);
/* dI/dt given Ki e, with back-calculation at a limit (tracking time t_track). */
double pi_integrator_rate(double ki_e, double raw, double lo, double hi, double t_track,
                          int mode);
/* Tracking time of the back-calculation: Kp / Ki (1 s if either is zero). */
double pi_tracking_time(double kp, double ki);
/* dI/dt of a PI with gains g for the error e and the raw output u. */
double pi_rate(const pi_gains *g, double e, double u, int mode);
/* The integrator with which a PI gives `output` at the error e (a bumpless start). */
double pi_bumpless_integrator(const pi_gains *g, double output, double e);

/* Ring-speed reference and valve sequence of a start (thesis Ch. 5). */
typedef struct ring_ramp {
    double start, time;         /* s: ramp_start, the main ramp's duration T */
    double pre_speed, pre_time; /* pre-tension: fraction of full belt speed, s */
    int shape;                  /* CST_RAMP_LINEAR or CST_RAMP_S_CURVE */
} ring_ramp;
double ring_reference_ramp(const ring_ramp *r, double w_free, double t, double anchor);

typedef struct valve_sequence {
    double fill_time, ramp_start, release_time; /* s */
    double fill_pressure, lockup_pressure, supply_pressure; /* Pa */
} valve_sequence;

enum { VALVE_CLOSED, VALVE_FILL, VALVE_RAMP, VALVE_LOCKUP, VALVE_RELEASED };
int valve_phase(const valve_sequence *v, double anchor, int locked);
double valve_command(const valve_sequence *v, int phase, double pi_out);
double valve_limit(double command, double supply_pressure);
double actuator_pressure_rate(double command, double pressure, double time_constant);

/* ------------------------------------------------------------------ motor */
double motor_pi_torque(const pi_gains *g, double w_ref, double w_input, double integrator,
                       int mode, double *error, double *raw);

/* An induction motor's torque-speed curve given as points (motor.curve = table,
 * cst_set_motor_curve): slips from 0 (synchronous speed) to at least 1 (standstill),
 * the torque at each and optionally the line current, with the slopes of their
 * monotone piecewise cubic interpolants (docs/model.md section 13, M6-M9). */
typedef struct motor_curve {
    int n;             /* points, 0: no curve */
    double *s, *T, *I; /* slip [-], torque [N m], current [A] (I NULL: no currents) */
    double *dT, *dI;   /* dT/ds [N m], dI/ds [A] at the points */
    int k_b;           /* the point of the largest torque, the breakdown point */
} motor_curve;
int motor_curve_set(motor_curve *c, int n, const double *s, const double *T, const double *I,
                    char *why, int size);
void motor_curve_free(motor_curve *c);
double motor_curve_torque(const motor_curve *c, double s);
double motor_curve_current(const motor_curve *c, double s);

/* An induction motor's nameplate and datasheet (motor.model = induction). */
typedef struct induction_data {
    double w_sync, w_rated, P_rated;       /* rad/s, rad/s, W */
    double breakdown_ratio, locked_rotor_ratio; /* T_b / T_n, T_LR / T_n (NaN: simple Kloss) */
    double I_rated;                        /* A (NaN: no current estimate) */
    double locked_rotor_current_ratio, no_load_current_ratio;
    double start_time;                     /* s of the direct-on-line start (NaN: running) */
    const motor_curve *curve;              /* the curve as points (NULL: the Kloss curve) */
} induction_data;
/* Its torque curve (Kloss's, or the points of a curve) and current estimate
 * (docs/model.md section 13). */
typedef struct induction_motor {
    double w_sync, T_rated, T_b, s_n, s_b, eps; /* rad/s, N m, N m, -, -, - (eps NaN: points) */
    double I0_sq, K_sq, si_sq;                  /* A^2, A^2, -; I0_sq < 0: no (M4) current */
    double start;                               /* s, NaN: on the line from t0 */
    const motor_curve *curve;                   /* NULL: the Kloss curve */
} induction_motor;
induction_data induction_data_from(const double *p, const motor_curve *curve);
int induction_setup(induction_motor *im, const induction_data *d, char *why, int size);
int induction_on(const induction_motor *im, double anchor);
int induction_has_current(const induction_motor *im);
double induction_torque(const induction_motor *im, double w);
double induction_current(const induction_motor *im, double w);
double induction_speed_for_torque(const induction_motor *im, double T);

/* ------------------------------------------------------------------- load */
enum { CAR_FREE = 0, CAR_FORWARD = 1, CAR_BACKWARD = 2, CAR_STUCK = 3 };
/* A rigid conveyor reflected to the carrier [N m, N m s]. */
typedef struct conveyor {
    double gravity, coulomb, viscous, breakaway;
} conveyor;

double load_conveyor_torque(const conveyor *c, int mode, double w_carrier);
double load_conveyor_event(const conveyor *c, int mode, double tau_load, double w_carrier);
int load_conveyor_start(const conveyor *c, double tau_held);
int load_conveyor_stop(const conveyor *c, double tau_held);
int load_conveyor_initial_mode(double w_carrier);

/* ----------------------------------------------------------------- signal */
typedef struct cst_signal {
    int n;            /* number of points, 0 = not set */
    int interp;       /* CST_INTERP_* */
    double *t, *v;
} cst_signal;

/* Value at time t, using the piece of the table that holds the anchor time
 * (the start of the current step), so a jump or kink at a breakpoint is seen
 * on the correct side. */
double signal_eval(const cst_signal *s, double t, double anchor);

#endif

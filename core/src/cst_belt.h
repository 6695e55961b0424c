/*
 * The conveyor belt behind the drive pulley (belt.c): its constants from the
 * belt data (DIN 22101), the rigid load they give at the carrier, and the
 * elastic belt of lumped masses joined by Kelvin-Voigt elements.
 * docs/model.md section 12 has the equations and their sources.
 *
 * The elastic belt is a closed loop of 2N elements of length l = L / N: the
 * return strand r_0 .. r_{N-1} runs from the drive pulley (head) to the tail
 * pulley, the carry strand c_{N-1} .. c_0 from the tail back to the head (c_0
 * arrives at the head, so T_1 = T(c_0) and T_2 = T(r_0)).  Node 0 rides on the
 * drive pulley (its mass is in the carrier's inertia); the return nodes rho_k
 * and carry nodes kappa_k (k = 1 .. N-1) lie at k l from the head; node N is
 * the tail pulley, on the take-up carriage.  States, folded so that the
 * Jacobian is banded (both strands at one place side by side):
 *
 *   block k = 0 .. N-1:  e(r_k), e(c_k), then for k < N-1: v(rho_{k+1}), v(kappa_{k+1})
 *   after block N-1:     v(tail), then the carriage speed (gravity take-up)
 *
 * with e the elongation of an element [m] and v the belt speed along its path,
 * forward positive [m/s].
 */
#ifndef CST_BELT_H
#define CST_BELT_H

#define CST_BELT_MAX_ELEMENTS 500

/* The Jacobian's structure in this layout: a belt state's rate depends on the
 * belt states at most 5 below and 5 above it (the carriage's speed and the
 * last return node's reach each other through the tail element's damping); the drive (the states before the belt) reaches the first four
 * belt states through T1 - T2, and only those four depend on the drive (on the
 * carrier's speed, the head node's). */
enum { BELT_BAND_LOWER = 5, BELT_BAND_UPPER = 5, BELT_COUPLING = 4 };

typedef struct belt_line {
    int n;       /* elements per strand N (0 = rigid belt) */
    int drives;  /* identical drives on the drive pulley */
    int gravity; /* gravity take-up (a carriage state) */
    double L, r, l;               /* strand length, pulley radius, element length [m] */
    double sin_d, cos_d;          /* incline of the strands */
    double m_carry, m_return;     /* moving mass per metre of each strand [kg/m] */
    double R_carry, R_return;     /* running resistance per metre (main + secondary) [N/m] */
    double G_carry, G_return;     /* gravity along the strand per metre, braking forward [N/m] */
    double kv;                    /* speed resistance per metre of strand [N s/m^2] */
    double kb, v_creep, v_stribeck;
    double EA, tau_d;             /* stiffness [N] and damping time c/k [s] */
    double k, c;                  /* one element: EA / l [N/m], tau_d EA / l [N s/m] */
    double T0, F_w, m_c, F_f;     /* take-up: tension each side at rest, weight, moving mass, friction */
    double J_tail, J_drive;       /* pulley inertias [kg m^2] */
    double m_head, m_tail;        /* node masses on the pulleys (belt only) [kg] */
    /* the whole belt */
    double mass, F_run, F_grav;   /* moving mass (pulleys reduced), running and lift resistance */
    double F_run_return;          /* running resistance of the return strand [N] */
    double F_speed;               /* total speed resistance per belt speed [N s/m] */
    double slip_limit;            /* e^(mu theta) */
    double sag_carry, sag_return; /* minimum tensions for the admissible sag [N] */
    double v_nominal;             /* belt speed at lockup [m/s] */
    double T_steady;              /* largest tension in steady running at v_nominal, all the drive
                                   * force at the head [N] (the elongations' error scale; with
                                   * followers the arrangement's is drives_steady_tension's) */
    double wave_carry, wave_return; /* sqrt(EA / m') of each strand [m/s] */
} belt_line;

/* Forces and powers of one evaluation of the elastic belt. */
typedef struct belt_forces {
    double head;      /* force the belt puts on the drive pulley, T1 - T2 + the head node's
                       * resistance [N], braking forward */
    double t1, t2;    /* tight and slack side tension at the drive pulley [N] */
    double p_res;     /* power of the resistances and gravity, all nodes [W] */
    double p_damp;    /* power dissipated in the elements' dampers [W] */
    double p_fric;    /* power of the take-up carriage's friction [W] */
    double v_tail, xdot;
} belt_forces;

int belt_state_count(const belt_line *b);
double belt_node_resistance(const belt_line *b, double R_run, double kv, double G, double v);
void belt_setup(belt_line *b, const double *p, double w_carrier_nominal);
void belt_rigid_load(const belt_line *b, double *inertia, double *coulomb, double *viscous,
                     double *gravity, double *breakaway);
void belt_rest_state(const belt_line *b, double v, double *yb);
/* Nodes of the carry strand (1 .. N-1; N: the tail pulley) whose speed a
 * drive's pulley sets, the belt's state of each then left at rest: several
 * drives (drives.c).  NULL: none. */
typedef struct belt_pins {
    int count;
    int node[4];
    double v[4];
} belt_pins;

double belt_head_force(const belt_line *b, const double *yb, double v_head, const belt_pins *pin,
                       belt_forces *out);
double belt_node_force(const belt_line *b, const double *yb, double v_head, const belt_pins *pin,
                       int k);
void belt_node_tensions(const belt_line *b, const double *yb, double v_head, const belt_pins *pin,
                        int k, double *t_in, double *t_out, double *v);
void belt_pulley_sides(double t_in, double t_out, double *t1, double *t2);
int belt_rhs(const belt_line *b, const double *yb, double v_head, const belt_pins *pin,
             double *fb, double *T_ret, double *T_car, belt_forces *out);
/* J of belt_rhs (no pins) in the band bj (row i's (i, j) at
 * bj[i (ml + mu + 1) + j - i + ml], added into) and d/dv_head of rows 0 .. 3 */
void belt_band_jacobian(const belt_line *b, const double *yb, double *bj, int ml, int mu,
                        double *head);
/* The gradients of belt_rhs's p_res, p_damp and p_fric by the belt's states
 * (into g[0..2], belt_state_count each) and the head node's speed (head[0..2]);
 * a free tail. */
void belt_power_gradients(const belt_line *b, const double *yb, double v_head, double *const g[3],
                          double head[3]);
double belt_strain_energy(const belt_line *b, const double *yb);
double belt_kinetic_energy(const belt_line *b, const double *yb, const belt_pins *pin);
double belt_speed_at(const belt_line *b, const double *yb, double v_head, const belt_pins *pin,
                     int node);
void belt_rigid_tensions(const belt_line *b, double drive_force, double v, int moving,
                         double *t1, double *t2);
double belt_slip_margin(const belt_line *b, double t1, double t2);
double belt_capstan_margin(double limit, double t1, double t2);
double belt_steady_max_tension(const belt_line *b, double head_share, int count, const int *node,
                               const double *share);

#endif

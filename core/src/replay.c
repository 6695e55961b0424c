/*
 * Relations of thesis Ch. 7 for replaying plant logs: the kinematics of the
 * measured speeds (Eqs. 3.2 and 6.1) and the torques that follow from the
 * measured input power when the gearbox runs steadily (Eqs. 7.1-7.7).  They use
 * the gearbox and clutch parameters of a model; the model need not be
 * initialised.
 */
#include "internal.h"

typedef struct gear_ratio {
    double n12;   /* N2 / N1 */
    double alpha; /* N_S / N_R = r_S / r_R */
} gear_ratio;

static int ratios(const cst_model *m, gear_ratio *g)
{
    const double n1 = P(m, INPUT_GEAR_TEETH), n2 = P(m, SECONDARY_GEAR_TEETH);
    const double ns = P(m, SUN_TEETH), nr = P(m, RING_TEETH), rr = P(m, RING_RADIUS);
    if (!(n1 > 0.0 && n2 > 0.0 && ns > 0.0 && nr > ns && rr > 0.0))
        return CST_E_PARAM;
    g->n12 = n2 / n1;
    g->alpha = ns / nr;
    return 0;
}

int replay_torque_ratios(const cst_model *m, double *theta_clutch, double *theta_load)
{
    gear_ratio g;
    if (ratios(m, &g))
        return CST_E_PARAM;
    *theta_clutch = g.n12 / g.alpha;          /* Eq. 7.3: (r_2 r_R) / (r_1 r_S) */
    *theta_load = g.n12 * (1.0 + 1.0 / g.alpha); /* Eq. 7.2: (r_2 / r_1) (1 + r_R / r_S) */
    return 0;
}

int cst_replay_kinematics(const cst_model *m, int n, const double *motor_speed,
                          const double *output_speed, double *omega_sun, double *omega_carrier,
                          double *omega_ring)
{
    gear_ratio g;
    if (ratios(m, &g))
        return CST_E_PARAM;
    for (int i = 0; i < n; i++) {
        const double wS = gearbox_sun_speed(g.n12, motor_speed[i]); /* Eq. 3.2 */
        const double wC = -output_speed[i]; /* forward output is negative */
        omega_sun[i] = wS;
        omega_carrier[i] = wC;
        omega_ring[i] = gearbox_ring_speed(g.alpha, wS, wC); /* Eq. 3.1 / 6.1 */
    }
    return 0;
}

int cst_replay_torques(const cst_model *m, int n, const double *input_power,
                       const double *motor_speed, const double *bias, const double *ring_accel,
                       double *tau_in, double *tau_clutch, double *tau_load)
{
    double theta_clutch, theta_load;
    if (replay_torque_ratios(m, &theta_clutch, &theta_load))
        return CST_E_PARAM;
    const double J_R = P(m, RING_INERTIA), zeta = P(m, MESH_LOSS);
    for (int i = 0; i < n; i++) {
        const double w = motor_speed[i];
        const double t0 = w > 0.0 ? input_power[i] / w : NAN; /* Eq. 7.4 */
        const double t = t0 - (bias ? bias[i] : 0.0);          /* Eq. 7.5 */
        tau_in[i] = t;
        /* the meshes get 1/(1 + zeta) of a driving input torque (C39) */
        const double tm = zeta > 0.0 && t > 0.0 ? t / (1.0 + zeta) : t;
        /* Eq. 3.8 with the mesh force of Eq. 7.1: tau_clutch = F r_R - J_R dw_R/dt */
        tau_clutch[i] = theta_clutch * tm - (ring_accel && isfinite(J_R) ? J_R * ring_accel[i] : 0.0);
        tau_load[i] = theta_load * tm;
    }
    return 0;
}

double cst_replay_viscous_input_torque(const cst_model *m)
{
    gear_ratio g;
    if (ratios(m, &g))
        return NAN;
    double beta = P(m, VISCOUS_DRAG);
    if (isnan(beta))
        beta = cst_viscous_drag_from_oil(P(m, FRICTION_SURFACES), P(m, OIL_VISCOSITY),
                                         P(m, OIL_DENSITY), P(m, OUTER_RADIUS),
                                         P(m, INNER_RADIUS), P(m, PLATE_CLEARANCE));
    /* the ring turns fastest with the load at rest and the motor at speed */
    const double w_ring_max = gearbox_free_ring_speed(g.alpha, g.n12, P(m, MOTOR_SPEED));
    const double tau_clutch = beta * w_ring_max;  /* Eq. 7.6 */
    return tau_clutch / (g.n12 / g.alpha);        /* Eq. 7.7, at the input */
}

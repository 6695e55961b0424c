/*
 * Input gear pair and planetary stage of the CST (thesis Ch. 3).
 *
 * Three rotating bodies, sun S, carrier C and ring R, each obeying
 *     J_i dw_i/dt + K_i F = kappa_i tau_i                      (Eqs. 3.6-3.8)
 * with K = [-r_S, r_S + r_R, -r_R] and kappa = diag(-1, 1, -1), and the
 * kinematic constraint (Eq. 3.1) differentiated once,
 *     sum_i K_i dw_i/dt = 0.
 * Together these are the 4x4 system of Eq. 3.9.  Eliminating the
 * accelerations of the free bodies gives the mesh force in closed form:
 *     F = (sum_free K_i kappa_i tau_i / J_i + sum_fixed K_i a_i)
 *         / (sum_free K_i^2 / J_i)
 * after which each free body's acceleration and each fixed body's reaction
 * torque follow from its own equation.  A body is "fixed" when its
 * acceleration is imposed: the ideal speed source on the sun (Eq. 3.17),
 * a locked clutch on the ring (Eq. 5.1) or a belt held by static friction on
 * the carrier.  tests/test_gearbox.py checks this against a numeric solve of
 * Eq. 3.9.
 *
 * Mesh and bearing losses (docs/model.md section 11, C39): while the sun
 * drives the meshes, i.e. the power P_sm = K_S F omega_S it gives them is
 * positive, the sun must also supply zeta times their torque, so that its
 * lever in its own equation is K_S (1 + zeta), the constraint's stays K_S,
 * and the meshes dissipate P_mesh = zeta P_sm.  With zeta = 0 (the thesis,
 * 3.1.1) or a sun that takes power from the meshes there is no loss.  The
 * denominator stays positive either way, so F has the sign of the numerator
 * and whether the sun drives is known before F is.
 *
 * The input gear pair (N1 on the motor, N2 on the sun shaft, n12 = N2 / N1)
 * relates the motor to the sun by Eqs. 3.2 and 3.5, and the three speeds are
 * tied by Eq. 3.1; those relations are the small functions below the solver.
 */
#include "internal.h"

#include <string.h>

static const double KAPPA[3] = {-1.0, 1.0, -1.0};

void gearbox_setup(gearbox *g, const double J[3], double r_sun, double r_ring, double mesh_loss)
{
    g->loss = mesh_loss;
    g->K[0] = -r_sun;
    g->K[1] = r_sun + r_ring;
    g->K[2] = -r_ring;
    for (int i = 0; i < 3; i++) {
        g->J[i] = J[i];
        g->inv_J[i] = 1.0 / J[i];
        g->K_over_J[i] = g->K[i] / J[i];
        g->K2_over_J[i] = g->K[i] * g->K[i] / J[i];
    }
}

/* The sun drives the meshes: K_S F omega_S > 0, for any F of sign s_F. */
static int sun_drives(const gearbox *g, double s_F, double w_sun)
{
    return g->loss > 0.0 && g->K[0] * s_F * w_sun > 0.0;
}

int gearbox_solve(const gearbox *g, const int fixed[3], double tau[3], double a[3], double w_sun,
                  double *F)
{
    double num = 0.0, den = 0.0;
    for (int i = 0; i < 3; i++) {
        if (fixed[i]) {
            num += g->K[i] * a[i];
        } else {
            num += g->K_over_J[i] * KAPPA[i] * tau[i];
            den += g->K2_over_J[i];
        }
    }
    /* each body's lever in its own equation: the sun's K_S (1 + zeta) while it
     * drives the meshes (C39) */
    double lever[3] = {g->K[0], g->K[1], g->K[2]};
    if (sun_drives(g, num, w_sun)) {
        lever[0] *= 1.0 + g->loss;
        if (!fixed[0])
            den += g->K2_over_J[0] * g->loss;
    }
    if (!(den > 0.0))
        return -1;
    const double f = num / den;
    int last = -1;
    for (int i = 0; i < 3; i++) {
        if (fixed[i]) {
            tau[i] = (g->J[i] * a[i] + lever[i] * f) * KAPPA[i]; /* kappa_i = 1 / kappa_i */
        } else {
            a[i] = (KAPPA[i] * tau[i] - lever[i] * f) * g->inv_J[i];
            if (last < 0 || fabs(g->K[i]) > fabs(g->K[last]))
                last = i;
        }
    }
    /* Each a_i above carries the rounding of a difference of two large torques.
     * Taking the free body with the largest lever from the constraint itself
     * makes K^T a vanish to the rounding of one short sum, so the integrator
     * keeps Eq. 3.1 to ~1e-12 even through finite-difference Jacobians. */
    double s = 0.0;
    for (int i = 0; i < 3; i++)
        if (i != last)
            s += g->K[i] * a[i];
    a[last] = -s / g->K[last];
    *F = f;
    return 0;
}

/* (C39): the power the meshes and bearings dissipate, zeta K_S F omega_S
 * while the sun drives them, else 0. [W] from [N], [rad/s] */
double gearbox_mesh_loss(const gearbox *g, double F, double w_sun)
{
    return sun_drives(g, F, w_sun) ? g->loss * g->K[0] * F * w_sun : 0.0;
}

/* Kinetic energy of the three bodies, 1/2 sum J_i omega_i^2, with the motor and
 * the conveyor in J_S and J_C. [J] */
double gearbox_kinetic_energy(const gearbox *g, double w_sun, double w_carrier, double w_ring)
{
    return 0.5 * (g->J[0] * w_sun * w_sun + g->J[1] * w_carrier * w_carrier +
                  g->J[2] * w_ring * w_ring);
}

/* ---- kinematics ------------------------------------------------------------ */

/* Eq. 3.1 solved for the ring: omega_R = omega_C (1 + alpha) - alpha omega_S,
 * with alpha = r_S / r_R (Eq. 3.3). [rad/s] */
double gearbox_ring_speed(double alpha, double w_sun, double w_carrier)
{
    return w_carrier * (1.0 + alpha) - alpha * w_sun;
}

/* Eq. 3.1 with the ring held (omega_R = 0): omega_C = alpha omega_S / (1 + alpha). [rad/s] */
double gearbox_carrier_speed_ring_held(double alpha, double w_sun)
{
    return alpha * w_sun / (1.0 + alpha);
}

/* Eq. 3.1 with the carrier held (omega_C = 0): omega_R = -alpha omega_S. [rad/s] */
double gearbox_ring_speed_carrier_held(double alpha, double w_sun)
{
    return -alpha * w_sun;
}

/* Ring speed with the carrier at rest and the input at w_input (Eqs. 3.1, 3.2):
 * alpha omega_in / (N2 / N1), the fastest the ring turns in a start. [rad/s] */
double gearbox_free_ring_speed(double alpha, double n12, double w_input)
{
    return alpha * w_input / n12;
}

/* Eq. 3.2: omega_S = -(N1 / N2) omega_in, with n12 = N2 / N1; the sun turns
 * negative while the input turns positive. [rad/s] */
double gearbox_sun_speed(double n12, double w_input)
{
    return -w_input / n12;
}

/* Eq. 3.2 solved for the input: omega_in = -(N2 / N1) omega_S. [rad/s] */
double gearbox_input_speed(double n12, double w_sun)
{
    return -n12 * w_sun;
}

/* Eq. 3.5: tau_sun = (r_2 / r_1) tau_in = (N2 / N1) tau_in. [N m] */
double gearbox_sun_torque(double n12, double tau_input)
{
    return n12 * tau_input;
}

/* Eq. 3.5 solved for the input torque. [N m] */
double gearbox_input_torque(double n12, double tau_sun)
{
    return tau_sun / n12;
}

/* ---- public ------------------------------------------------------------------ */

int cst_gearbox_accelerations(const double J[3], double r_sun, double r_ring,
                              const double tau[3], double out[4])
{
    double o[5];
    const int rc = cst_gearbox_lossy_accelerations(J, r_sun, r_ring, tau, 0.0, 0.0, o);
    if (rc == CST_OK)
        memcpy(out, o, 4 * sizeof(double));
    return rc;
}

int cst_gearbox_lossy_accelerations(const double J[3], double r_sun, double r_ring,
                                    const double tau[3], double mesh_loss, double w_sun,
                                    double out[5])
{
    if (!(J[0] > 0.0 && J[1] > 0.0 && J[2] > 0.0 && r_sun > 0.0 && r_ring > 0.0 &&
          mesh_loss >= 0.0 && isfinite(mesh_loss)))
        return CST_E_PARAM;
    gearbox g;
    gearbox_setup(&g, J, r_sun, r_ring, mesh_loss);
    const int fixed[3] = {0, 0, 0};
    double t[3] = {tau[0], tau[1], tau[2]};
    double a[3];
    double F;
    if (gearbox_solve(&g, fixed, t, a, w_sun, &F) != 0)
        return CST_E_PARAM;
    out[0] = a[0];
    out[1] = a[1];
    out[2] = a[2];
    out[3] = F;
    out[4] = gearbox_mesh_loss(&g, F, w_sun);
    return CST_OK;
}

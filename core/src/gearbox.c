/*
 * Planetary stage of the CST (thesis Ch. 3).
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
 */
#include "internal.h"

static const double KAPPA[3] = {-1.0, 1.0, -1.0};

void gearbox_setup(gearbox *g, const double J[3], double r_sun, double r_ring)
{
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

int gearbox_solve(const gearbox *g, const int fixed[3], double tau[3], double a[3], double *F)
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
    if (!(den > 0.0))
        return -1;
    const double f = num / den;
    int last = -1;
    for (int i = 0; i < 3; i++) {
        if (fixed[i]) {
            tau[i] = (g->J[i] * a[i] + g->K[i] * f) * KAPPA[i]; /* kappa_i = 1 / kappa_i */
        } else {
            a[i] = (KAPPA[i] * tau[i] - g->K[i] * f) * g->inv_J[i];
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

int cst_gearbox_accelerations(const double J[3], double r_sun, double r_ring,
                              const double tau[3], double out[4])
{
    if (!(J[0] > 0.0 && J[1] > 0.0 && J[2] > 0.0 && r_sun > 0.0 && r_ring > 0.0))
        return CST_E_PARAM;
    gearbox g;
    gearbox_setup(&g, J, r_sun, r_ring);
    const int fixed[3] = {0, 0, 0};
    double t[3] = {tau[0], tau[1], tau[2]};
    double a[3];
    double F;
    if (gearbox_solve(&g, fixed, t, a, &F) != 0)
        return CST_E_PARAM;
    out[0] = a[0];
    out[1] = a[1];
    out[2] = a[2];
    out[3] = F;
    return CST_OK;
}

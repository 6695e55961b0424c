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

int gearbox_solve(const double J[3], const double K[3], const int fixed[3], double tau[3],
                  double a[3], double *F)
{
    double num = 0.0, den = 0.0;
    for (int i = 0; i < 3; i++) {
        if (fixed[i]) {
            num += K[i] * a[i];
        } else {
            num += K[i] * KAPPA[i] * tau[i] / J[i];
            den += K[i] * K[i] / J[i];
        }
    }
    if (!(den > 0.0))
        return -1;
    const double f = num / den;
    int last = -1;
    for (int i = 0; i < 3; i++) {
        if (fixed[i]) {
            tau[i] = (J[i] * a[i] + K[i] * f) / KAPPA[i];
        } else {
            a[i] = (KAPPA[i] * tau[i] - K[i] * f) / J[i];
            if (last < 0 || fabs(K[i]) > fabs(K[last]))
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
            s += K[i] * a[i];
    a[last] = -s / K[last];
    *F = f;
    return 0;
}

int cst_gearbox_accelerations(const double J[3], double r_sun, double r_ring,
                              const double tau[3], double out[4])
{
    if (!(J[0] > 0.0 && J[1] > 0.0 && J[2] > 0.0 && r_sun > 0.0 && r_ring > 0.0))
        return CST_E_PARAM;
    const double K[3] = {-r_sun, r_sun + r_ring, -r_ring};
    const int fixed[3] = {0, 0, 0};
    double t[3] = {tau[0], tau[1], tau[2]};
    double a[3];
    double F;
    if (gearbox_solve(J, K, fixed, t, a, &F) != 0)
        return CST_E_PARAM;
    out[0] = a[0];
    out[1] = a[1];
    out[2] = a[2];
    out[3] = F;
    return CST_OK;
}

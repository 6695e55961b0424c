/*
 * Wet clutch torque (thesis Eqs. 4.1-4.8, and the lockup of Eq. 5.1).
 *
 * A slipping clutch transmits
 *     tau_clutch = mu(T) F_app R_e N_f tanh(omega_slip / gamma) + beta_v omega_slip   (4.4, 4.7)
 * with mu(T) = C1 T + C2 (4.3), F_app = A_piston p - F_spring (4.6) and the
 * effective radius R_e of Eq. 4.5.  The first term's amplitude mu F_app R_e N_f
 * is the clutch's holding capacity.  With the stick-slip lockup model the tanh
 * is replaced by the sign of the slip (a Coulomb law) and a held ring is a
 * discrete mode: the clutch then carries whatever reaction keeps the ring at
 * rest (Eq. 5.1), for as long as that stays within the capacity.
 */
#include "internal.h"

/* Eq. 4.3: mu(T) = C1 T + C2, T in degC.  Held at zero should a very hot
 * disc drive the linear law negative. [-] */
double clutch_friction(double slope, double offset, double temperature)
{
    const double mu = slope * temperature + offset;
    return mu > 0.0 ? mu : 0.0;
}

/* Eq. 4.2 / 4.6 without the max(): the caller decides, by its engagement
 * mode, whether the pack is closed. [N] from [m^2], [Pa], [N] */
double clutch_applied_force(double piston_area, double pressure, double spring_force)
{
    return piston_area * pressure - spring_force;
}

/* Eq. 4.5: R_e = 2/3 (R_o^3 - R_i^3) / (R_o^2 - R_i^2). [m] */
double cst_effective_radius(double outer_radius, double inner_radius)
{
    const double ro = outer_radius, ri = inner_radius;
    return 2.0 / 3.0 * (ro * ro * ro - ri * ri * ri) / (ro * ro - ri * ri);
}

/* Eq. 4.18: A_clutch = pi (R_o^2 - R_i^2), one face of a disc. [m^2] */
double clutch_friction_area(double outer_radius, double inner_radius)
{
    return CST_PI * (outer_radius * outer_radius - inner_radius * inner_radius);
}

/* Eq. 4.7 with mu_dyn = nu rho_oil (Eq. 4.8); r_m is the mean radius.
 * [N m s] from [-], [m^2/s], [kg/m^3], [m], [m], [m] */
double cst_viscous_drag_from_oil(double friction_surfaces, double kinematic_viscosity,
                                 double oil_density, double outer_radius,
                                 double inner_radius, double plate_clearance)
{
    const double mu_dyn = kinematic_viscosity * oil_density;
    const double rm = 0.5 * (outer_radius + inner_radius);
    const double area = clutch_friction_area(outer_radius, inner_radius);
    return friction_surfaces * mu_dyn * area * rm * rm / plate_clearance;
}

/* Amplitude of Eq. 4.4 (Eq. 4.1): the torque the clutch can hold,
 * mu F_app R_e N_f. [N m] */
double clutch_capacity(const clutch_law *c, double mu, double F_app)
{
    return mu * F_app * c->arm;
}

/* Eq. 4.4 with the viscous drag of Eq. 4.7 (signed with the slip): the torque
 * of the slipping clutch on the ring, positive braking a ring that turns
 * forward.  The tanh switch of Eq. 4.4, or with the stick-slip model the
 * full capacity against the direction of slip (backward != 0: the ring turns
 * backward). [N m] from [N m], [rad/s] */
double clutch_slip_torque(const clutch_law *c, double capacity, double w_slip, int backward)
{
    double friction;
    if (c->lockup == CST_LOCKUP_SWITCH)
        friction = capacity * tanh(w_slip / c->gamma);
    else
        friction = backward ? -capacity : capacity;
    return friction + c->beta_v * w_slip;
}

/* Eq. 4.1 solved for the force: the F_app behind a commanded torque, where
 * the clutch is driven by its torque rather than its force (0 without a
 * friction law). [N] */
double clutch_force_for_torque(const clutch_law *c, double mu, double torque)
{
    if (mu * c->arm > 0.0)
        return fabs(torque) / (mu * c->arm);
    return 0.0;
}

/* Eq. 5.1's condition: >= 0 while the clutch holds the reaction torque that
 * keeps the ring at rest. [N m] */
double clutch_hold_margin(double capacity, double torque)
{
    return capacity - fabs(torque);
}

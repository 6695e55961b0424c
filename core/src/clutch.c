/*
 * Wet clutch torque model (thesis Eqs. 4.1-4.8).  The torque law itself,
 * which depends on the lockup model, is assembled in model.c from these
 * pieces.
 */
#include "internal.h"

/* Eq. 4.3: mu(T) = C1 T + C2, T in degC.  Held at zero should a very hot
 * disc drive the linear law negative. */
double clutch_friction(double slope, double offset, double temperature)
{
    const double mu = slope * temperature + offset;
    return mu > 0.0 ? mu : 0.0;
}

/* Eq. 4.2 / 4.6 without the max(): the caller decides, by its engagement
 * mode, whether the pack is closed. */
double clutch_applied_force(double piston_area, double pressure, double spring_force)
{
    return piston_area * pressure - spring_force;
}

/* Eq. 4.5 */
double cst_effective_radius(double outer_radius, double inner_radius)
{
    const double ro = outer_radius, ri = inner_radius;
    return 2.0 / 3.0 * (ro * ro * ro - ri * ri * ri) / (ro * ro - ri * ri);
}

/* Eq. 4.7 with mu_dyn = nu rho_oil (Eq. 4.8); r_m is the mean radius. */
double cst_viscous_drag_from_oil(double friction_surfaces, double kinematic_viscosity,
                                 double oil_density, double outer_radius,
                                 double inner_radius, double plate_clearance)
{
    const double mu_dyn = kinematic_viscosity * oil_density;
    const double rm = 0.5 * (outer_radius + inner_radius);
    const double area = CST_PI * (outer_radius * outer_radius - inner_radius * inner_radius);
    return friction_surfaces * mu_dyn * area * rm * rm / plate_clearance;
}

/*
 * The lube oil's properties against temperature (docs/model.md, Cooling,
 * section 2.6, Eqs. C10-C14):
 *
 *   rho(T) = rho_ref [1 - beta (T - T_ref)]                               (C10)
 *   c_p(T) = c_ref + c' (T - T_ref)                                      (C11)
 *   k(T)   = k_ref + k' (T - T_ref)                                      (C12)
 *   log10 log10(nu + 0.7) = A - B log10(T + 273.15), nu in mm^2/s          (C13)
 *   H(T)   = c_ref (T - T_ref) + c'/2 (T - T_ref)^2                        (C14)
 *
 * Walther's law (ASTM D341) passes through (T_ref, nu_ref) and (100 degC,
 * nu_100).  Without nu_100 the viscosity is the constant nu_ref, and with
 * beta = 0 the density is rho_ref itself (the thesis's oil, Eqs. 4.7-4.8):
 * those branches return the parameter unchanged, bit for bit.
 */
#include "internal.h"

#define KELVIN 273.15

/* Z(nu) = log10 log10(nu + 0.7) of ASTM D341, nu in m^2/s. */
static double walther_z(double nu)
{
    return log10(log10(nu * 1e6 + 0.7));
}

/* The oil's constants from the parameters: (C13)'s A and B through the two
 * viscosities, when nu_100 is given. */
void oil_setup(oil_props *o, double nu_ref, double rho_ref, double T_ref, double nu_100,
               double beta, double cp_ref, double cp_slope, double k_ref, double k_slope)
{
    o->nu_ref = nu_ref;
    o->rho_ref = rho_ref;
    o->T_ref = T_ref;
    o->beta = beta;
    o->cp_ref = cp_ref;
    o->cp_slope = cp_slope;
    o->k_ref = k_ref;
    o->k_slope = k_slope;
    o->walther = isfinite(nu_100);
    o->wA = o->wB = 0.0;
    if (o->walther) {
        const double z1 = walther_z(nu_ref), z2 = walther_z(nu_100);
        const double x1 = log10(T_ref + KELVIN), x2 = log10(100.0 + KELVIN);
        o->wB = (z1 - z2) / (x2 - x1);
        o->wA = z1 + o->wB * x1;
    }
}

/* (C10): rho(T), or rho_ref itself when beta = 0. [kg/m^3] from [degC] */
double oil_density(const oil_props *o, double T)
{
    if (o->beta == 0.0)
        return o->rho_ref;
    return o->rho_ref * (1.0 - o->beta * (T - o->T_ref));
}

/* (C13): the kinematic viscosity by Walther's law, or nu_ref itself without
 * nu_100. [m^2/s] from [degC] */
double oil_viscosity(const oil_props *o, double T)
{
    if (!o->walther)
        return o->nu_ref;
    /* 10^(10^x) as exp(ln 10 exp(ln 10 x)): two exponentials, cheaper than pow */
    const double ln10 = 2.302585092994045684;
    return (exp(ln10 * exp(ln10 * (o->wA - o->wB * log10(T + KELVIN)))) - 0.7) * 1e-6;
}

/* (C11): c_p(T). [J/(kg K)] from [degC] */
double oil_heat_capacity(const oil_props *o, double T)
{
    return o->cp_ref + o->cp_slope * (T - o->T_ref);
}

/* (C12): k(T). [W/(m K)] from [degC] */
double oil_conductivity(const oil_props *o, double T)
{
    return o->k_ref + o->k_slope * (T - o->T_ref);
}

/* Pr = nu rho c_p / k at T (the dynamic viscosity of Eq. 4.8). [-] */
double oil_prandtl(const oil_props *o, double T)
{
    return oil_viscosity(o, T) * oil_density(o, T) * oil_heat_capacity(o, T) /
           oil_conductivity(o, T);
}

/* (C14): the specific enthalpy above T_ref. [J/kg] from [degC] */
double oil_enthalpy(const oil_props *o, double T)
{
    const double x = T - o->T_ref;
    return o->cp_ref * x + 0.5 * o->cp_slope * x * x;
}

/* The inverse of (C14): the rise dT with H(T + dT) - H(T) = dh,
 * dT = 2 dh / (c_p(T) + sqrt(c_p(T)^2 + 2 c' dh)), exact as c' -> 0. [K] from
 * [degC], [J/kg] */
double oil_temperature_rise(const oil_props *o, double T, double dh)
{
    const double c = oil_heat_capacity(o, T);
    return 2.0 * dh / (c + sqrt(c * c + 2.0 * o->cp_slope * dh));
}

/* (C10)-(C13) and Pr at T, each law evaluated once. */
void oil_point_at(const oil_props *o, double T, oil_point *p)
{
    p->T = T;
    p->rho = oil_density(o, T);
    p->nu = oil_viscosity(o, T);
    p->cp = oil_heat_capacity(o, T);
    p->k = oil_conductivity(o, T);
    p->pr = p->nu * p->rho * p->cp / p->k;
}

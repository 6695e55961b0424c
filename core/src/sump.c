/*
 * The oil path outside the pack (docs/model.md, Cooling, section 3, Eqs.
 * C31-C36): pump -> cooler -> pack -> sump -> pump.
 *
 *   M_s c_p(T_s) dT_s/dt = mdot [H(T_out) - H(T_in)] - Q_cooler
 *                          - UA_case (T_s - T_air)                           (C31)
 *   counterflow: eps = [1 - e^(-NTU(1-C_r))] / [1 - C_r e^(-NTU(1-C_r))]       (C33)
 *   cross flow, both unmixed: eps = 1 - exp[(NTU^0.22/C_r)(e^(-C_r NTU^0.78) - 1)]  (C34)
 *   Q_cooler = eps C_min (T_s - T_c,in)                                         (C35)
 *   H(T_in)  = H(T_s) - Q_cooler / mdot                                         (C36)
 *
 * by effectiveness-NTU (Incropera et al. 2007, section 11.4), C_oil = mdot
 * c_p(T_s), C_c = mdot_c c_c, NTU = UA / C_min, C_r = C_min / C_max.
 */
#include "internal.h"

/* (C33): counterflow effectiveness, with the removable singularity at
 * C_r = 1 expanded to first order in NTU (1 - C_r). [-] */
double cooler_counterflow(double ntu, double cr)
{
    if (!(ntu > 0.0))
        return 0.0;
    const double a = ntu * (1.0 - cr);
    if (fabs(a) < 1e-8) {
        const double e0 = ntu / (1.0 + ntu);
        return e0 + a * (1.0 - e0) * e0 / (2.0 * ntu);
    }
    const double ex = exp(-a);
    return (1.0 - ex) / (1.0 - cr * ex);
}

/* (C34): cross flow with both fluids unmixed; 1 - exp(-NTU) at C_r = 0. [-] */
double cooler_crossflow(double ntu, double cr)
{
    if (!(ntu > 0.0))
        return 0.0;
    if (cr < 1e-12)
        return -expm1(-ntu);
    const double p22 = pow(ntu, 0.22); /* and NTU^0.78 = NTU / NTU^0.22 */
    return -expm1(p22 / cr * expm1(-cr * (ntu / p22)));
}

/* (C33)-(C35): the heat the cooler takes from oil of capacity rate c_oil at
 * T_s, the coolant entering at c->T_in. [W] from [W/K], [degC] */
double cooler_duty(const cooler_law *c, double c_oil, double T_s)
{
    const double c_min = dmin(c_oil, c->c_coolant), c_max = dmax(c_oil, c->c_coolant);
    if (!(c_min > 0.0))
        return 0.0;
    const double ntu = c->ua / c_min, cr = c_min / c_max;
    const double eps = c->crossflow ? cooler_crossflow(ntu, cr) : cooler_counterflow(ntu, cr);
    return eps * c_min * (T_s - c->T_in);
}

/* (C31): dT_s/dt of the sump for the stream's heat q_stream = mdot [H(T_out)
 * - H(T_in)], the cooler's duty and the case's loss, both also out. [K/s] from
 * [W], [W], [W], [J/K] */
double sump_temperature_rate(double q_stream, double q_cooler, double q_case, double m_cp)
{
    return (q_stream - q_cooler - q_case) / m_cp;
}

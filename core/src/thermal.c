/*
 * Separator disc temperature: the lumped heat balance of thesis Eqs. 4.9-4.14.
 *
 *   P_gen     = omega_slip tau_clutch / N_sep                         (4.9)
 *   P_removed = HTC A_clutch (T_SD - T_amb)                           (4.10)
 *   HTC       = HTC_table(F_app, |omega_slip|) G(s)                    (4.11)
 *   G(s)      = exp(-tau_delay s) / (tau_i s + 1), tau_1 rising, tau_2 falling  (4.12)
 *   dT_SD/dt  = (P_gen - P_removed) / (M_SD C_p,SD)                    (4.13)
 *   M_SD      = rho_SD V_SD, V_SD = A_clutch d_SD                      (4.14, 4.20)
 *
 * The table and the delay's history are htc.c; the delay is taken by the
 * method of steps (the history of the undelayed value, read tau_delay back),
 * the lag is a state whose time constant switches with the sign of
 * h_in - h (a discrete mode).
 */
#include "internal.h"

/* Eqs. 4.13-4.14 with V_SD = A_clutch d_SD (Eq. 4.20): M_SD C_p,SD.
 * [J/K] from [kg/m^3], [m^2], [m], [J/(kg K)] */
double thermal_heat_capacity(double density, double area, double thickness,
                             double specific_heat)
{
    return density * area * thickness * specific_heat;
}

/* HTC_table(F_app, |omega_slip|) of Eq. 4.11 in the current grid cell, or the
 * constant, times the scale: the HTC before delay and lag. [W/(m^2 K)]
 * The table is read at (*force, *speed): at F_app (>= 0) and |omega_slip|, or
 * at the reference clutch's equivalent force and speed (the same contact
 * pressure and sliding speed, docs/model.md section 8). [N], [rad/s] */
double thermal_htc_now(const htc_source *src, int cell_f, int cell_n, double F_app,
                       double w_slip, double *force, double *speed)
{
    *force = F_app > 0.0 ? F_app : 0.0;
    *speed = fabs(w_slip);
    if (src->equivalent) {
        *force = *force / src->area * src->ref_area;
        *speed = *speed * src->R_e / src->ref_radius;
    }
    if (!src->table)
        return src->constant * src->scale;
    return htc_table_eval_cell(src->table, cell_f, cell_n, *force, *speed) * src->scale;
}

/* The delay of Eq. 4.12: the undelayed HTC tau_delay ago, from the history.
 * Within a step anchored at `anchor` a jump tau_delay before the anchor is
 * read on its right. [W/(m^2 K)] */
double thermal_htc_delayed(const htc_history *h, double delay, double t, double anchor)
{
    const double tq = t - delay;
    const int right = tq <= anchor - delay + 1e-9 * (1.0 + fabs(t));
    return history_eval(h, tq, right);
}

/* The lag of Eq. 4.12: dh/dt = (h_in - h) / tau_i, tau_1 while rising, tau_2
 * while falling. [W/(m^2 K s)] */
double thermal_htc_lag_rate(double h_in, double h, int mode, double rise_time,
                            double fall_time)
{
    return (h_in - h) / (mode == LAG_RISE ? rise_time : fall_time);
}

/* Event function of the lag's mode: >= 0 while h_in - h has the mode's sign.
 * The lag settles on a constant input to within rounding, where rise and fall
 * give the same (zero) rate: it switches only beyond a band of 1e-10 of the
 * HTC, so that rounding cannot make it chatter. */
double thermal_htc_lag_event(int mode, double h_in, double h)
{
    return (mode == LAG_RISE ? h_in - h : h - h_in) + 1e-10 * dmax(fabs(h), 1.0);
}

/* Eqs. 4.9, 4.10 and 4.13: dT_SD/dt of a disc at T, its share of the clutch
 * power omega_slip tau_clutch (P_gen, the whole clutch's power shared by N_sep
 * discs) in, and P_removed = HTC A_clutch (T - T_amb) out to the oil, which is
 * also left in *removed. [K/s] from [W], [W/(m^2 K)], [degC], [degC] */
double thermal_temperature_rate(const disc_thermal *d, double clutch_power, double htc,
                                double T, double T_amb, double *removed)
{
    *removed = htc * d->area * (T - T_amb);
    return (clutch_power / d->discs - *removed) / d->heat_capacity;
}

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
 * With the cooling options (docs/model.md, Cooling) the separator receives
 * phi P / N_sep and loses n_c Q_face (C3, C5); the three-node pack adds the
 * friction-disc cores (C45, C46); the damage indices integrate (C51, C52).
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

/* Eq. 4.10, (C2): the heat one cooled face passes to its oil, HTC A_clutch
 * (T_SD - T_in) (T_in = T_amb without an oil path). [W] from [W/(m^2 K)],
 * [m^2], [degC], [degC] */
double thermal_face_heat(double htc, double area, double T, double T_in)
{
    return htc * area * (T - T_in);
}

/* Eqs. 4.9 and 4.13 with (C3), (C5): dT_SD/dt of a separator that receives
 * phi P / N_sep of the clutch power omega_slip tau_clutch and loses n_c Q_face
 * to the oil, which is also left in *removed.  With n_c = phi = 1 (the thesis)
 * the factors multiply exactly, so this is Eq. 4.13 bit for bit.
 * [K/s] from [W], [W] */
double thermal_temperature_rate(const disc_thermal *d, double clutch_power, double q_face,
                                double *removed)
{
    *removed = q_face * d->faces;
    return (clutch_power / d->discs * d->phi - *removed) / d->heat_capacity;
}

/* (C4): the share of frictional heat entering the steel when two
 * semi-infinite bodies share the interface temperature, phi = e_s/(e_s + e_l),
 * e = sqrt(k rho c). [-] from [W/(m K)], [kg/m^3], [J/(kg K)] of each */
double thermal_effusivity_split(double k_s, double rho_s, double c_s, double k_l,
                                double rho_l, double c_l)
{
    const double e_s = sqrt(k_s * rho_s * c_s), e_l = sqrt(k_l * rho_l * c_l);
    return e_s / (e_s + e_l);
}

/* (C45)-(C46): the three-node pack's separator and friction-disc rates, for
 * the heats q_s, q_d one face's channel takes from the separator and the disc
 * (C44) and the lands' conduction G_land (T_SD - T_d) (C41), over N_f faces.
 * [K/s] from [W], [W], [W], [degC], [degC] */
void thermal_three_node_rates(const disc_thermal *d, const disc_node *dn, double clutch_power,
                              double q_s, double q_d, double T_s, double T_d, double *dT_s,
                              double *dT_d)
{
    const double q_land = dn->g_land * (T_s - T_d);
    *dT_s = (d->phi * clutch_power - dn->faces * (q_land + q_s)) / (d->discs * d->heat_capacity);
    *dT_d = ((1.0 - d->phi) * clutch_power + dn->faces * (q_land - q_d)) / dn->heat_capacity;
}

/* (C51): the oil's oxidation rate relative to T_ox, doubling every
 * `doubling` kelvin, in equivalent hours per second. [h/s] from [degC] */
double thermal_oxidation_rate(double T, double T_ox, double doubling)
{
    return exp2((T - T_ox) / doubling) / 3600.0;
}

/* (C52): the separator's excess over the lining limit, max(0, T - T_lim). [K] */
double thermal_excess(double T, double T_lim)
{
    return T > T_lim ? T - T_lim : 0.0;
}

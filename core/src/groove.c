/*
 * The groove-flow heat transfer coefficient and the oil stream's limit
 * (docs/model.md, Cooling, sections 2.1-2.5 and 4, Eqs. C15-C27, C42-C44).
 *
 * One friction face's grooves are a duct of N_g parallel channels through
 * which its share of the lube flow passes:
 *
 *   u   = mdot_ch / (rho(T_b) N_g w d),  D_h = 2 w d / (w + d)          (C15, C16)
 *   Re  = u D_h / nu(T_b),  Pr = mu c_p / k,  Gz = Re Pr D_h / L
 *   Nu_lam  = [3.66 + 0.0668 Gz / (1 + 0.04 Gz^(2/3))] (mu_b / mu_w)^0.14      (C18)
 *   Nu_turb = Gnielinski with Petukhov's f, entry factor, (Pr_b/Pr_w)^0.11     (C19)
 *   Nu  = (1 - s) Nu_lam + s Nu_turb,  s the cubic smoothstep on 2300..4000    (C20)
 *   h_g = C_g Nu k(T_b) / D_h                                                  (C21)
 *   h_r = C_r k (|omega_slip| / nu)^(1/2) Pr^(1/3) at T_f = (T_SD + T_in)/2     (C22)
 *   h   = f_p s_h [(phi_g h_g)^n + h_r^n]^(1/n),  f_p = 1/(1 + p_c / p_ref)     (C23, C24)
 *
 * and the stream's limit: a face cannot give its channel more than the oil
 * can take, Q_face = eps C_ch (T_SD - T_in), eps = 1 - exp(-h A / C_ch)
 * (C25-C27).  Bulk properties at the channel inlet T_b = T_in, wall
 * factors at T_SD.
 */
#include "internal.h"

#define RE_LAMINAR 2300.0
#define RE_TURBULENT 4000.0

/* (C20): the turbulent weight s(x) = x^2 (3 - 2x), x = (Re - 2300)/1700
 * clipped to [0, 1]; C1 at both joins. [-] */
double groove_turbulent_weight(double re)
{
    const double x = (re - RE_LAMINAR) / (RE_TURBULENT - RE_LAMINAR);
    if (x <= 0.0)
        return 0.0;
    if (x >= 1.0)
        return 1.0;
    return x * x * (3.0 - 2.0 * x);
}

/* (C18) without the wall factor: Hausen's mean Nusselt number of thermally
 * developing laminar flow at a constant wall temperature. [-] */
static double nusselt_hausen(double gz)
{
    const double c = cbrt(gz); /* gz^(2/3) = cbrt(gz)^2, cheaper than pow */
    return 3.66 + 0.0668 * gz / (1.0 + 0.04 * c * c);
}

/* (C19) without the Prandtl-ratio factor: Gnielinski (1976) with Petukhov's
 * friction factor and the entry factor 1 + (D_h/L)^(2/3); Re > 2300 only. [-] */
static double nusselt_gnielinski(double re, double pr, double dh_over_l)
{
    const double lf = 0.790 * log(re) - 1.64;
    const double f8 = 1.0 / (lf * lf) / 8.0;
    const double nu = f8 * (re - 1000.0) * pr / (1.0 + 12.7 * sqrt(f8) * (pow(pr, 2.0 / 3.0) - 1.0));
    return nu * (1.0 + pow(dh_over_l, 2.0 / 3.0));
}

/* (C15)-(C21): the groove term C_g h_g on the groove footprint of one face,
 * for the face's mass flow mdot_ch, the oil at the bulk temperature (b) and at
 * the wall's (w); *re gets the Reynolds number (may be NULL).
 * [W/(m^2 K)] from [kg/s] */
double groove_htc_at(const groove_law *g, const oil_point *b, const oil_point *w, double mdot_ch,
                     double *re)
{
    const double u = mdot_ch / (b->rho * g->count * g->width * g->depth);
    const double Re = u * g->dh / b->nu;
    const double gz = Re * b->pr * g->dh / g->length;
    const double mu_ratio = b->nu * b->rho / (w->nu * w->rho);
    const double nu_lam = nusselt_hausen(gz) * pow(mu_ratio, 0.14);
    const double s = groove_turbulent_weight(Re);
    double nusselt = nu_lam;
    if (s > 0.0) {
        const double nu_turb =
            nusselt_gnielinski(Re, b->pr, g->dh / g->length) * pow(b->pr / w->pr, 0.11);
        nusselt = (1.0 - s) * nu_lam + s * nu_turb;
    }
    if (re)
        *re = Re;
    return g->cg * nusselt * b->k / g->dh;
}

/* (C15)-(C21) at the bulk temperature T_b and the wall temperature T_w. */
double groove_htc(const groove_law *g, const oil_props *o, double mdot_ch, double T_b,
                  double T_w, double *re)
{
    oil_point b, w;
    oil_point_at(o, T_b, &b);
    oil_point_at(o, T_w, &w);
    return groove_htc_at(g, &b, &w, mdot_ch, re);
}

/* (C22) without the slip: C_r k (1/nu)^(1/2) Pr^(1/3) of the oil at the film
 * temperature, so that h_r = factor sqrt(|omega_slip|). [W s^(1/2)/(m^2 K)] */
double groove_slip_factor(const groove_law *g, const oil_point *f)
{
    if (g->cr == 0.0)
        return 0.0;
    return g->cr * f->k / sqrt(f->nu) * cbrt(f->pr);
}

/* (C22): the rotating-disc term at the film temperature T_f. [W/(m^2 K)] from
 * [rad/s], [degC] */
double groove_slip_htc(const groove_law *g, const oil_props *o, double w_slip, double T_f)
{
    oil_point f;
    oil_point_at(o, T_f, &f);
    return groove_slip_factor(g, &f) * sqrt(fabs(w_slip));
}

/* (C24): the pressure factor 1/(1 + p_c/p_ref), p_c = F_app / A_clutch; 1
 * without p_ref. [-] from [N] */
double groove_pressure_factor(const groove_law *g, double F_app)
{
    if (!g->has_pref)
        return 1.0;
    return 1.0 / (1.0 + dmax(F_app, 0.0) / g->area / g->p_ref);
}

/* (C23): h = f_p s_h [(phi_g h_g)^n + h_r^n]^(1/n) on A_clutch, for the
 * groove term h_g (C21) and the slip term h_r (C22). [W/(m^2 K)] */
double groove_combine(const groove_law *g, double h_g, double h_r, double F_app)
{
    const double a = g->phi_g * h_g;
    double h;
    if (g->n == 2.0)
        h = sqrt(a * a + h_r * h_r);
    else
        h = pow(pow(a, g->n) + pow(h_r, g->n), 1.0 / g->n);
    return h * groove_pressure_factor(g, F_app) * g->scale;
}

/* (C25): eps / NTU = (1 - exp(-NTU)) / NTU, with its limit 1 at NTU = 0. [-] */
double stream_eps_over_ntu(double ntu)
{
    return ntu < 1e-300 ? 1.0 : -expm1(-ntu) / ntu;
}

/* (C25)-(C27): the heat one face gives its channel, Q_face = eps C_ch
 * (T_w - T_in), eps = 1 - exp(-h A / C_ch); *eps gets eps (may be NULL).
 * [W] from [W/(m^2 K)], [m^2], [W/K], [degC], [degC] */
double stream_face_heat(double h, double area, double c_ch, double T_w, double T_in, double *eps)
{
    const double e = -expm1(-h * area / c_ch);
    if (eps)
        *eps = e;
    return c_ch * e * (T_w - T_in);
}

/* (C43)-(C44): the channel between two walls, the separator at T_s with
 * conductance ua_s and the disc at T_d with ua_d, the oil entering at T_in:
 * plug flow relaxes towards T_eq with N = (ua_s + ua_d)/C_ch transfer units,
 * and the walls see the channel's mean temperature T_bar.  c_ch is the
 * capacity rate at the mean of T_in and T_eq (the caller's oil). Leaves the
 * heats per face from the separator and the disc in *q_s, *q_d [W], and the
 * channel's effectiveness 1 - exp(-N) in *eps. */
void stream_two_walls(const oil_props *o, double mdot_ch, double ua_s, double ua_d, double T_s,
                      double T_d, double T_in, double *q_s, double *q_d, double *eps)
{
    const double ua = ua_s + ua_d;
    double T_bar = T_in;
    *eps = 0.0;
    if (ua > 0.0) {
        const double T_eq = (ua_s * T_s + ua_d * T_d) / ua;
        const double c_ch = mdot_ch * oil_heat_capacity(o, 0.5 * (T_in + T_eq));
        const double ntu = ua / c_ch;
        T_bar = T_eq - (T_eq - T_in) * stream_eps_over_ntu(ntu);
        *eps = -expm1(-ntu);
    }
    *q_s = ua_s * (T_s - T_bar);
    *q_d = ua_d * (T_d - T_bar);
}

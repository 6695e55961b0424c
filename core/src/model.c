/*
 * Model assembly: wires the components (gearbox.c, clutch.c, thermal.c,
 * control.c, motor.c, load.c, signal.c) into one evaluation of the model, its
 * right-hand side, its event functions and its output channels, and hands
 * them to the solver.
 *
 * State vector (entries present depending on the configuration, laid out by
 * init.c):
 *   omega_S, omega_C, omega_R   planetary speeds (gearbox kinematics only)
 *   I_ring                      ring-speed PI integrator (torque or pressure PI)
 *   I_motor                     motor speed PI integrator
 *   p                           clutch pressure (actuator with a lag)
 *   T_SD                        separator disc temperature, degC
 *   h                           HTC after the rise/fall lag
 *   Q, Q_cool, W_in, W_load     energy integrals (quadratures)
 *
 * Discrete modes, each with an event function that is >= 0 while the mode is
 * consistent with the state (see ros_callbacks in cst_solver.h; switched in
 * modes.c):
 *   ring      slipping forward / backward, or locked (stick-slip, Eq. 5.1)
 *   carrier   free (torque load), moving forward / backward, or stuck
 *   ring PI, motor PI   free or at a limit (back-calculation anti-windup)
 *   engage    piston force above the return spring or not (max() of Eq. 4.6)
 *   lag       HTC rising or falling (separate time constants, Eq. 4.12)
 *   cells     the HTC table's grid cell in force and in speed
 *   trend     disc temperature rising or falling (locates the peak)
 */
#include "internal.h"

#include <string.h>

/* ---- one evaluation, in stages --------------------------------------------- */

/* Speeds: the gearbox's states, or the prescribed slip of a clutch rig. */
static void eval_speeds(const cst_model *m, double t, const double *y, alg *a)
{
    if (m->kin == CST_KIN_GEARBOX) {
        a->wS = y[m->ix_wS];
        a->wC = y[m->ix_wC];
        a->wR = y[m->ix_wR];
    } else {
        a->wR = model_signal(m, CST_SIG_SLIP_SPEED, t);
    }
    a->wm = gearbox_input_speed(m->n12, a->wS); /* Eq. 3.2 */
}

/* The oil arriving at the pack (docs/model.md, Cooling, section 3): the lube
 * mass flow mdot = rho(T_pump) Q (C9), and the inlet temperature, T_amb without
 * a sump, the sump's without a cooler (C32), else the cooler's outlet (C36). */
static void eval_oil_inlet(const cst_model *m, const double *y, alg *a)
{
    a->T_in = a->T_amb;
    a->T_air = isnan(P(m, SUMP_AIR_TEMPERATURE)) ? a->T_amb : P(m, SUMP_AIR_TEMPERATURE);
    if (m->ix_Td >= 0)
        a->T_d = y[m->ix_Td];
    if (!m->stream)
        return;
    const double T_pump = m->sump ? y[m->ix_Ts] : a->T_amb;
    a->mdot = oil_density(&m->oil, T_pump) * m->lube_flow;
    if (!m->sump)
        return;
    a->T_s = y[m->ix_Ts];
    a->T_in = a->T_s;
    if (m->cooler) {
        a->q_cooler = cooler_duty(&m->cool, a->mdot * oil_heat_capacity(&m->oil, a->T_s), a->T_s);
        a->T_in = a->T_s + oil_temperature_rise(&m->oil, a->T_s, -a->q_cooler / a->mdot);
    }
}

/* The oil's properties at T in cache slot k (0: T_in, 1: T_SD, 2: the film). */
static const oil_point *oil_at(const cst_model *m, int k, double T)
{
    oil_point *p = &m->oil_cache[k];
    if (!(p->T == T))
        oil_point_at(&m->oil, T, p);
    return p;
}

/* Disc and oil temperatures, and the friction coefficient of Eq. 4.3. */
static void eval_temperatures(const cst_model *m, double t, const double *y, alg *a)
{
    a->T = y[m->ix_T];
    a->T_amb = model_has_signal(m, CST_SIG_AMBIENT_TEMPERATURE)
                   ? model_signal(m, CST_SIG_AMBIENT_TEMPERATURE, t)
                   : P(m, AMBIENT_TEMPERATURE);
    a->mu = m->has_friction ? clutch_friction(P(m, FRICTION_SLOPE), P(m, FRICTION_OFFSET), a->T)
                            : 0.0;
    eval_oil_inlet(m, y, a);
}

/* Ring-speed reference (a table if given, else the ramp) and the error of the
 * ring-speed controller (thesis Ch. 5). */
static void eval_ring_reference(const cst_model *m, double t, const double *y, alg *a)
{
    if (model_has_signal(m, CST_SIG_RING_SPEED_REFERENCE))
        a->w_ref = model_signal(m, CST_SIG_RING_SPEED_REFERENCE, t);
    else
    {
        const ring_ramp r = {P(m, RAMP_START), P(m, RAMP_TIME), P(m, PRETENSION_SPEED),
                             P(m, PRETENSION_TIME), (int)P(m, RAMP_SHAPE)};
        a->w_ref = ring_reference_ramp(&r, m->w_ring_free, t, m->anchor);
    }
    a->e_ring = a->wR - a->w_ref;
    if (m->host) /* a follower's controller tracks its torque share instead */
        a->e_ring = drives_share_error(m, t, y, a);
}

/* The piston's force on the pack at pressure p, Eq. 4.6 with max(): none until
 * it overcomes the return spring (the engage mode). */
static double piston_force(const cst_model *m, double p)
{
    return m->m_eng ? clutch_applied_force(P(m, PISTON_AREA), p, P(m, RETURN_SPRING_FORCE)) : 0.0;
}

/* The clutch's drive: the valve command of the start sequence (or the command
 * input), the pressure, and the applied force of Eq. 4.6; or a prescribed
 * force.  F_app stays NaN where the clutch is driven by its torque. */
static void eval_actuation(const cst_model *m, double t, const double *y, int locked, alg *a)
{
    a->F_app = NAN;
    if (m->ctrl == CST_CTRL_PRESSURE_PI) {
        /* a follower's share controller runs on while its clutch holds (D6) */
        const int phase = valve_phase(&m->valve, m->anchor, locked && !m->host);
        double pi_out = 0.0;
        if (phase == VALVE_RAMP) { /* the ring-speed PI acts on the pressure */
            a->ring_pi_active = 1;
            a->u_ring = m->valve.fill_pressure + m->ring_pi.kp * a->e_ring + y[m->ix_Iring];
            pi_out = pi_output(a->u_ring, m->ring_pi.lo, m->ring_pi.hi, m->m_rpi);
        }
        a->p_cmd = valve_command(&m->valve, phase, pi_out);
    } else if (m->ctrl == CST_CTRL_PRESSURE_COMMAND) {
        a->p_cmd = valve_limit(model_signal(m, CST_SIG_PRESSURE_COMMAND, t),
                               m->valve.supply_pressure);
    }
    if (model_is_pressure(m)) {
        a->p = m->ix_p >= 0 ? y[m->ix_p] : a->p_cmd;
        a->F_app = piston_force(m, a->p);
    } else if (m->ctrl == CST_CTRL_PRESCRIBED_FORCE) {
        a->F_app = model_signal(m, CST_SIG_APPLIED_FORCE, t);
    }
}

/* Motor: an ideal speed source (the sun held, Eq. 3.17), a torque input, the
 * PI speed controller or the induction motor's curve; its torque reaches the
 * sun by Eq. 3.5. */
static void eval_motor(const cst_model *m, double t, const double *y, alg *a, int fixed[3])
{
    if (m->motor == CST_MOTOR_SPEED_SOURCE) {
        fixed[0] = 1;
        return;
    }
    if (m->motor == CST_MOTOR_TORQUE) {
        a->tau_m = model_signal(m, CST_SIG_MOTOR_TORQUE, t);
    } else if (m->motor == CST_MOTOR_INDUCTION) {
        if (induction_on(&m->im, m->anchor)) { /* off the line before a DOL start */
            a->tau_m = induction_torque(&m->im, a->wm);
            a->I_m = induction_current(&m->im, a->wm);
        }
    } else {
        a->motor_pi_active = 1;
        const double w_ref = model_has_signal(m, CST_SIG_MOTOR_SPEED_REFERENCE)
                                 ? model_signal(m, CST_SIG_MOTOR_SPEED_REFERENCE, t)
                                 : m->w_motor;
        a->tau_m = motor_pi_torque(&m->motor_pi, w_ref, a->wm, y[m->ix_Imot], m->m_mpi,
                                   &a->e_mot, &a->u_mot);
    }
    a->tau[0] = gearbox_sun_torque(m->n12, a->tau_m);
}

/* Load on the carrier: a torque (input or constant), the conveyor, which
 * holds the carrier while stuck, or the elastic belt's pull on the drive
 * pulley, shared by its drives. */
static void eval_load(const cst_model *m, double t, const double *y, alg *a, int fixed[3])
{
    if (m->host) { /* a follower on a pulley of its master's belt */
        a->tau[1] = drives_follower_torque(m, y, a->wC);
    } else if (m->load == CST_LOAD_BELT) {
        const belt_line *b = &m->belt;
        belt_pins pins;
        a->tau[1] = b->r *
                    belt_head_force(b, y + m->ix_belt, -b->r * a->wC, drives_pins(m, y, &pins),
                                    &a->belt) /
                    b->drives;
    } else if (m->load == CST_LOAD_TORQUE)
        a->tau[1] = model_has_signal(m, CST_SIG_LOAD_TORQUE)
                        ? model_signal(m, CST_SIG_LOAD_TORQUE, t)
                        : P(m, LOAD_TORQUE);
    else if (m->m_car == CAR_STUCK)
        fixed[1] = 1;
    else
        a->tau[1] = load_conveyor_torque(&m->conv, m->m_car, a->wC);
}

/* Clutch torque: the held ring's reaction (Eq. 5.1), a prescribed torque, the
 * torque PI's command, or the torque law of Eq. 4.4; and the holding
 * capacity. */
static void eval_clutch(const cst_model *m, double t, const double *y, int locked, alg *a,
                        int fixed[3])
{
    if (m->ctrl == CST_CTRL_TORQUE_PI)
        a->cap = P(m, MAX_CLUTCH_TORQUE);
    else if (m->ctrl == CST_CTRL_PRESCRIBED_TORQUE)
        a->cap = fabs(model_signal(m, CST_SIG_CLUTCH_TORQUE, t));
    else
        a->cap = clutch_capacity(&m->clutch, a->mu, a->F_app);
    if (locked) {
        fixed[2] = 1;
    } else if (m->ctrl == CST_CTRL_PRESCRIBED_TORQUE) {
        a->tau[2] = model_signal(m, CST_SIG_CLUTCH_TORQUE, t);
    } else if (m->ctrl == CST_CTRL_TORQUE_PI) {
        a->ring_pi_active = 1;
        a->u_ring = m->ring_pi.kp * a->e_ring + y[m->ix_Iring];
        a->tau[2] = pi_output(a->u_ring, m->ring_pi.lo, m->ring_pi.hi, m->m_rpi);
    } else if (m->drag_varies) {
        /* (C6): Eqs. 4.7-4.8 with the oil at the pack inlet */
        clutch_law c = m->clutch;
        const oil_point *o = oil_at(m, 0, a->T_in);
        c.beta_v = cst_viscous_drag_from_oil(P(m, FRICTION_SURFACES), o->nu, o->rho,
                                             P(m, OUTER_RADIUS), P(m, INNER_RADIUS),
                                             P(m, PLATE_CLEARANCE));
        a->tau[2] = clutch_slip_torque(&c, a->cap, a->wR, m->m_ring == RING_SLIP_NEG);
    } else {
        a->tau[2] = clutch_slip_torque(&m->clutch, a->cap, a->wR, m->m_ring == RING_SLIP_NEG);
    }
}

/* The planetary stage, Eq. 3.9: accelerations, mesh force and the reactions of
 * held bodies. */
static int eval_gearbox(cst_model *m, double t, alg *a, const int fixed[3])
{
    if (gearbox_solve(&m->gear, fixed, a->tau, a->a, a->wS, &a->F) != 0)
        return set_error(m, CST_E_STATE,
                         "gearbox over-constrained at t = %.9g s: sun, carrier and ring are "
                         "all held",
                         t);
    if (m->motor == CST_MOTOR_SPEED_SOURCE)
        a->tau_m = gearbox_input_torque(m->n12, a->tau[0]);
    if (m->ix_Qmesh >= 0)
        a->p_mesh = gearbox_mesh_loss(&m->gear, a->F, a->wS);
    return 0;
}

/* The undelayed HTC's drivers, read at F_app and omega_R: the table's (or the
 * constant's) value h_now, and with groove flow |omega_slip| and F_app (C8). */
static void eval_htc_now(const cst_model *m, alg *a)
{
    a->h_now = thermal_htc_now(&m->htc_src, m->m_cell_f, m->m_cell_n, a->F_app, a->wR, &a->F_lk,
                               &a->n_lk);
    if (m->groove)
        model_groove_drivers(a);
}

/* The HTC before the lag (Eq. 4.11; C8): the table or the constant read at the
 * delayed value, or groove flow (C21-C24) with its slip and force delayed: the
 * groove term at T_b = T_in with the wall at T_SD, the slip term at the film
 * temperature, both of the current temperatures. */
static void eval_htc(const cst_model *m, double t, const double *y, alg *a)
{
    eval_htc_now(m, a);
    if (m->groove) {
        struct groove_cache *gc = m->groove_cache;
        if (!(gc->T_in == a->T_in && gc->T_sd == a->T && gc->mdot == a->mdot)) {
            const oil_point *b = oil_at(m, 0, a->T_in), *w = oil_at(m, 1, a->T);
            gc->h_g = groove_htc_at(&m->grv, b, w, a->mdot / m->dnode.faces, &gc->re);
            gc->sf = groove_slip_factor(&m->grv, oil_at(m, 2, 0.5 * (a->T + a->T_in)));
            gc->T_in = a->T_in;
            gc->T_sd = a->T;
            gc->mdot = a->mdot;
        }
        a->h_g = gc->h_g;
        a->re = gc->re;
        const double sf = gc->sf;
        a->h_now = groove_combine(&m->grv, a->h_g, sf * sqrt(a->n_lk), a->F_lk);
        if (m->has_delay) {
            const double w_d = thermal_htc_delayed(&m->hist, m->delay, t, m->anchor);
            /* the force enters only the pressure factor (C24) */
            const double F_d =
                m->grv.has_pref ? thermal_htc_delayed(&m->hist_f, m->delay, t, m->anchor) : 0.0;
            a->h_in = groove_combine(&m->grv, a->h_g, sf * sqrt(fabs(w_d)), F_d);
        } else {
            a->h_in = a->h_now;
        }
    } else {
        a->h_in = m->has_delay ? thermal_htc_delayed(&m->hist, m->delay, t, m->anchor) : a->h_now;
    }
    a->h = m->has_lag ? y[m->ix_h] : a->h_in;
}

/* The lumped pack (C2, C5, C27, C29): one face's heat to its channel, with
 * the stream limit or without (thesis Eq. 4.10), dT_SD/dt and the heat into
 * the pack oil. */
static void eval_lumped_pack(const cst_model *m, alg *a)
{
    double q_face;
    if (m->limit) {
        const double c_ch =
            a->mdot * oil_heat_capacity(&m->oil, 0.5 * (a->T_in + a->T)) / m->dnode.faces;
        q_face = stream_face_heat(a->h, m->disc.area, c_ch, a->T, a->T_in, &a->eps);
        a->h_eff = c_ch * a->eps / m->disc.area;
    } else {
        q_face = thermal_face_heat(a->h, m->disc.area, a->T, a->T_in);
        a->h_eff = a->h;
        a->eps = 0.0;
    }
    a->dT = thermal_temperature_rate(&m->disc, a->power, q_face, &a->P_rem);
    a->q_pack = m->disc.discs * a->P_rem;
    if (m->disc.phi != 1.0) /* (C3): the rest of the heat enters the oil */
        a->q_pack += (1.0 - m->disc.phi) * a->power;
}

/* The three-node pack (C42-C46): the separator's and the disc's conductances
 * to one channel, its heats, and the rates of both nodes. */
static void eval_three_node_pack(const cst_model *m, alg *a)
{
    const disc_node *dn = &m->dnode;
    const double ua_s = a->h * m->disc.area;
    double ua_d = 0.0;
    if (dn->area_g > 0.0) { /* the groove term of eval_htc, undelayed and unlagged */
        const double h_gd = a->h_g * groove_pressure_factor(&m->grv, a->F_app) * m->grv.scale;
        if (h_gd > 0.0)
            ua_d = dn->area_g / (1.0 / h_gd + dn->r_bottom);
    }
    double q_s, q_d;
    a->eps = 0.0;
    if (m->limit) {
        stream_two_walls(&m->oil, a->mdot / dn->faces, ua_s, ua_d, a->T, a->T_d, a->T_in, &q_s,
                         &q_d, &a->eps);
    } else {
        q_s = ua_s * (a->T - a->T_in);
        q_d = ua_d * (a->T_d - a->T_in);
    }
    thermal_three_node_rates(&m->disc, dn, a->power, q_s, q_d, a->T, a->T_d, &a->dT, &a->dTd);
    a->q_pack = dn->faces * (q_s + q_d);
    a->P_rem = a->q_pack / m->disc.discs;
    a->h_eff = a->T != a->T_in ? q_s / (m->disc.area * (a->T - a->T_in)) : a->h;
}

/* The oil leaving the pack (C28, C30) and the sump (C31). */
static void eval_oil_outlet(const cst_model *m, const double *y, alg *a)
{
    a->q_out = a->q_pack;
    a->T_out = a->T_in;
    if (a->mdot > 0.0)
        a->T_out = a->T_in + oil_temperature_rise(&m->oil, a->T_in, a->q_pack / a->mdot);
    if (m->pack_oil) {
        a->T_po = y[m->ix_Tpo];
        a->q_out = a->mdot * (oil_enthalpy(&m->oil, a->T_po) - oil_enthalpy(&m->oil, a->T_in));
        a->dTpo = (a->q_pack - a->q_out) / (m->pack_oil_mass * oil_heat_capacity(&m->oil, a->T_po));
        a->T_out = a->T_po;
    }
    if (m->sump) {
        a->q_case = P(m, SUMP_CASE_UA) * (a->T_s - a->T_air);
        /* the oil from the pack and, with the losses, the meshes' heat (C31, C39) */
        const double q_in = m->ix_Qmesh >= 0 ? a->q_out + a->p_mesh : a->q_out;
        a->dTs = sump_temperature_rate(q_in, a->q_cooler, a->q_case,
                                       m->sump_mass * oil_heat_capacity(&m->oil, a->T_s));
    }
}

/* Separator disc temperature, Eqs. 4.9-4.13: the force behind a commanded
 * torque (for the table), the HTC now, delayed and lagged, and dT/dt; with
 * the cooling options the pack's other nodes and the oil path. */
static void eval_heat(const cst_model *m, double t, const double *y, alg *a)
{
    a->power = a->wR * a->tau[2];
    eval_htc(m, t, y, a);
    if (m->three_node)
        eval_three_node_pack(m, a);
    else
        eval_lumped_pack(m, a);
    eval_oil_outlet(m, y, a);
}

/* The speeds, torques, mesh force and applied force.  With `htc_only` the
 * motor, the load and the planetary stage are left out unless the applied
 * force comes from a torque only they give (a held ring's reaction): the HTC's
 * drivers are F_app and omega_R alone, and the values they get are the same. */
static int eval_mechanics(cst_model *m, double t, const double *y, alg *a, int htc_only)
{
    memset(a, 0, sizeof *a);
    const int gear = m->kin == CST_KIN_GEARBOX;
    const int locked = gear && m->m_ring == RING_LOCKED;
    int fixed[3] = {0, 0, 0};
    eval_speeds(m, t, y, a);
    eval_temperatures(m, t, y, a);
    eval_ring_reference(m, t, y, a);
    eval_actuation(m, t, y, locked, a);
    const int force_known = !isnan(a->F_app) || model_has_signal(m, CST_SIG_APPLIED_FORCE);
    const int torques = gear && !(htc_only && (force_known || !locked));
    if (torques) {
        eval_motor(m, t, y, a, fixed);
        eval_load(m, t, y, a, fixed);
    }
    eval_clutch(m, t, y, locked, a, fixed);
    if (torques) {
        const int rc = eval_gearbox(m, t, a, fixed);
        if (rc)
            return rc;
    }
    /* the force behind a commanded torque (for the table and the groove flow's
     * pressure factor) */
    if (isnan(a->F_app))
        a->F_app = model_has_signal(m, CST_SIG_APPLIED_FORCE)
                       ? model_signal(m, CST_SIG_APPLIED_FORCE, t)
                       : clutch_force_for_torque(&m->clutch, a->mu, a->tau[2]);
    return 0;
}

/* The HTC's undelayed drivers: h_now (the table or the constant), or groove
 * flow's |omega_slip| and F_app (C8), as eval_htc finds them. */
int model_htc_drivers(cst_model *m, double t, const double *y, alg *a)
{
    if (model_is_pressure(m) && m->ix_p >= 0) {
        /* the pressure is a state: F_app from it alone, as eval_actuation finds it */
        eval_speeds(m, t, y, a);
        a->F_app = piston_force(m, y[m->ix_p]);
    } else {
        const int rc = eval_mechanics(m, t, y, a, 1);
        if (rc)
            return rc;
    }
    eval_htc_now(m, a);
    return 0;
}

int model_eval(cst_model *m, double t, const double *y, alg *a)
{
    const int rc = eval_mechanics(m, t, y, a, 0);
    if (rc)
        return rc;
    eval_heat(m, t, y, a);
    return 0;
}

/* ---- right-hand side ------------------------------------------------------ */

/* The drive's rates: every state but the belt's. */
static void drive_rates(const cst_model *m, const alg *a, double *f)
{
    if (m->kin == CST_KIN_GEARBOX) {
        f[m->ix_wS] = a->a[0];
        f[m->ix_wC] = a->a[1];
        f[m->ix_wR] = a->a[2];
        f[m->ix_Win] = -a->tau[0] * a->wS;
        f[m->ix_Wload] = -a->tau[1] * a->wC;
        if (m->ix_Qmesh >= 0)
            f[m->ix_Qmesh] = a->p_mesh;
    }
    if (m->ix_Iring >= 0)
        f[m->ix_Iring] = a->ring_pi_active ? pi_rate(&m->ring_pi, a->e_ring, a->u_ring, m->m_rpi)
                                          : 0.0;
    if (m->ix_Imot >= 0)
        f[m->ix_Imot] = pi_rate(&m->motor_pi, a->e_mot, a->u_mot, m->m_mpi);
    if (m->ix_p >= 0)
        f[m->ix_p] = actuator_pressure_rate(a->p_cmd, a->p, P(m, ACTUATOR_TIME_CONSTANT));
    f[m->ix_T] = a->dT;
    if (m->ix_h >= 0)
        f[m->ix_h] = thermal_htc_lag_rate(a->h_in, a->h, m->m_lag, P(m, HTC_RISE_TIME),
                                          P(m, HTC_FALL_TIME));
    f[m->ix_Q] = a->power;
    f[m->ix_Qcool] = a->q_pack;
    /* the cooling's, border states before an elastic belt (model_lay_out) */
    if (m->ix_Td >= 0)
        f[m->ix_Td] = a->dTd;
    if (m->ix_Tpo >= 0)
        f[m->ix_Tpo] = a->dTpo;
    if (m->ix_Ts >= 0)
        f[m->ix_Ts] = a->dTs;
    if (m->ix_Qres >= 0)
        f[m->ix_Qres] = a->q_out;
    if (m->ix_Qcooler >= 0) {
        f[m->ix_Qcooler] = a->q_cooler;
        f[m->ix_Qcase] = a->q_case;
    }
}

/* One evaluation of the model into a and the drive's rates from it. */
static int drive_eval(cst_model *m, double t, const double *y, alg *a, double *f)
{
    const int rc = model_eval(m, t, y, a);
    if (!rc)
        drive_rates(m, a, f);
    return rc;
}

/* The rates of the states before the belt (the solver's border) alone: the
 * drive's, the belt's pull on it through one evaluation of the head node. */
static int rhs_border(void *ctx, double t, const double *y, double *f)
{
    alg a;
    return drive_eval(ctx, t, y, &a, f);
}

/* The belt's block of the Jacobian (belt.c) and its coupling to the carrier's
 * speed, the head node's speed being -r omega_C. */
static int band_jacobian(void *ctx, double t, const double *y, double *bj, double *F)
{
    (void)t;
    const cst_model *m = ctx;
    const belt_line *b = &m->belt;
    double head[BELT_COUPLING];
    belt_band_jacobian(b, y + m->ix_belt, bj, m->w->ml, m->w->mu, head);
    for (int i = 0; i < BELT_COUPLING; i++)
        F[i * m->w->nb + m->ix_wC] = -b->r * head[i];
    return 0;
}

/* The rows of the belt's quadratures (its resistances', dampers' and take-up
 * friction's work, the take-up's travel) in the Jacobian: the gradients of
 * their powers by the belt's states and, through the head node's speed
 * -r omega_C, by the carrier's. */
static int quad_jacobian(void *ctx, double t, const double *y, double *jq, int *qi)
{
    (void)t;
    const cst_model *m = ctx;
    const belt_line *b = &m->belt;
    const int nd = m->w->n_dyn, ns = belt_state_count(b);
    double *g[3] = {jq + m->ix_belt, jq + nd + m->ix_belt, jq + 2 * nd + m->ix_belt}, head[3];
    belt_power_gradients(b, y + m->ix_belt, -b->r * y[m->ix_wC], g, head);
    qi[0] = m->ix_Wres;
    qi[1] = m->ix_Wdamp;
    for (int q = 0; q < 2; q++)
        jq[q * nd + m->ix_wC] = -b->r * head[q];
    if (m->ix_x < 0)
        return 2;
    qi[2] = m->ix_Wfric;
    jq[2 * nd + m->ix_wC] = -b->r * head[2];
    qi[3] = m->ix_x; /* x' = the carriage's speed, the belt's last state */
    jq[3 * nd + m->ix_belt + ns - 1] = 1.0;
    return 4;
}

int model_rhs(void *ctx, double t, const double *y, double *f)
{
    cst_model *m = ctx;
    alg a;
    const int rc = drive_eval(m, t, y, &a, f);
    if (rc)
        return rc;
    if (m->ix_belt >= 0) {
        const belt_line *b = &m->belt;
        belt_forces bf;
        belt_pins pins;
        belt_rhs(b, y + m->ix_belt, -b->r * a.wC, drives_pins(m, y, &pins), f + m->ix_belt,
                 m->belt_T, m->belt_T + b->n, &bf);
        f[m->ix_Wres] = bf.p_res;
        f[m->ix_Wdamp] = bf.p_damp;
        if (m->ix_x >= 0) {
            f[m->ix_Wfric] = bf.p_fric;
            f[m->ix_x] = bf.xdot;
        }
    }
    return 0;
}

/* The rates, bit for bit model_rhs's, and the Jacobian from the same evaluation. */
static int model_jacobian_cb(void *ctx, double t, const double *y, double *f, double *jac)
{
    alg a;
    const int rc = drive_eval(ctx, t, y, &a, f);
    return rc ? rc : model_jacobian(ctx, t, &a, jac);
}

/* ---- event functions ---------------------------------------------------------- */

void model_events_from(const cst_model *m, const alg *a, double *g)
{
    for (int k = 0; k < N_EV; k++)
        g[k] = 1.0;
    const int gear = m->kin == CST_KIN_GEARBOX;
    const double sr = m->m_ring == RING_SLIP_NEG ? -1.0 : 1.0;
    if (m->m_ring == RING_LOCKED)
        g[EV_RING] = m->lockup == CST_LOCKUP_SWITCH ? 1.0 : clutch_hold_margin(a->cap, a->tau[2]);
    else if (gear && m->lockup == CST_LOCKUP_SWITCH) /* Eq. 5.1's omega_R,tol, once the
                                                       * clutch can hold anything */
        g[EV_RING] = a->cap > 0.0 ? sr * a->wR - P(m, LOCKUP_TOLERANCE) : 1.0;
    else
        g[EV_RING] = sr * a->wR;

    if (m->load == CST_LOAD_CONVEYOR && gear)
        g[EV_CARRIER] = load_conveyor_event(&m->conv, m->m_car, a->tau[1], a->wC);
    if (a->ring_pi_active)
        g[EV_RING_PI] = pi_event(a->u_ring, m->ring_pi.lo, m->ring_pi.hi, m->m_rpi);
    if (a->motor_pi_active)
        g[EV_MOTOR_PI] = pi_event(a->u_mot, m->motor_pi.lo, m->motor_pi.hi, m->m_mpi);
    if (model_is_pressure(m)) {
        const double d =
            clutch_applied_force(P(m, PISTON_AREA), a->p, P(m, RETURN_SPRING_FORCE));
        g[EV_ENGAGE] = m->m_eng ? d : -d;
    }
    if (m->has_lag)
        g[EV_LAG] = thermal_htc_lag_event(m->m_lag, a->h_in, a->h);
    g[EV_TREND] = m->m_trend == TREND_UP ? a->dT : -a->dT;
    if (m->use_table) {
        g[EV_CELL_F] = htc_cell_margin(m->htc.force, m->htc.nf, m->m_cell_f, a->F_lk);
        g[EV_CELL_N] = htc_cell_margin(m->htc.speed, m->htc.nn, m->m_cell_n, a->n_lk);
    }
}

void model_events_cb(void *ctx, double t, const double *y, double *g)
{
    cst_model *m = ctx;
    alg a;
    if (model_eval(m, t, y, &a) != 0) {
        for (int k = 0; k < N_EV; k++)
            g[k] = 1.0;
        return;
    }
    model_events_from(m, &a, g);
}

/* ---- outputs ------------------------------------------------------------------------ */

/* (C37)'s stores: the separators, the friction discs, the pack oil and the
 * sump, from their initial temperatures, the oil's by its enthalpy (C14). [J] */
double model_heat_stored(const cst_model *m, const double *y)
{
    double q = m->disc.discs * m->disc.heat_capacity * (y[m->ix_T] - m->T0);
    if (m->ix_Td >= 0)
        q += m->dnode.heat_capacity * (y[m->ix_Td] - m->Td0);
    if (m->ix_Tpo >= 0)
        q += m->pack_oil_mass *
             (oil_enthalpy(&m->oil, y[m->ix_Tpo]) - oil_enthalpy(&m->oil, m->Tpo0));
    if (m->ix_Ts >= 0)
        q += m->sump_mass * (oil_enthalpy(&m->oil, y[m->ix_Ts]) - oil_enthalpy(&m->oil, m->Ts0));
    return q;
}

/* The cooling's output channels (docs/outputs.md). */
static void model_cooling_outputs(const cst_model *m, const double *y, const alg *a, double *out)
{
    out[CST_OUT_OIL_INLET_TEMPERATURE] = a->T_in;
    out[CST_OUT_OIL_OUTLET_TEMPERATURE] = a->T_out;
    out[CST_OUT_SUMP_TEMPERATURE] = m->sump ? a->T_s : a->T_amb;
    out[CST_OUT_PACK_OIL_TEMPERATURE] = a->T_out;
    out[CST_OUT_DISC_CORE_TEMPERATURE] = m->three_node ? a->T_d : a->T;
    out[CST_OUT_COOLER_DUTY] = a->q_cooler;
    out[CST_OUT_CASE_HEAT_FLOW] = a->q_case;
    out[CST_OUT_PACK_HEAT_FLOW] = a->q_pack;
    out[CST_OUT_HTC_EFFECTIVE] = a->h_eff;
    out[CST_OUT_HTC_CONVECTIVE] = a->h_now;
    out[CST_OUT_GROOVE_REYNOLDS] = m->groove ? a->re : 0.0;
    out[CST_OUT_CHANNEL_EFFECTIVENESS] = a->eps;
    out[CST_OUT_LUBE_MASS_FLOW] = a->mdot;
    out[CST_OUT_HEAT_STORED] = model_heat_stored(m, y);
    out[CST_OUT_COOLER_HEAT] = m->ix_Qcooler >= 0 ? y[m->ix_Qcooler] : 0.0;
    out[CST_OUT_CASE_HEAT] = m->ix_Qcase >= 0 ? y[m->ix_Qcase] : 0.0;
    const double q_mesh = m->ix_Qmesh >= 0 ? y[m->ix_Qmesh] : 0.0;
    /* without a sump the meshes' heat, too, goes into the constant-temperature oil */
    out[CST_OUT_RESERVOIR_HEAT] =
        m->sump ? 0.0 : (m->ix_Qres >= 0 ? y[m->ix_Qres] : y[m->ix_Qcool]);
    if (!m->sump && m->ix_Qmesh >= 0)
        out[CST_OUT_RESERVOIR_HEAT] += q_mesh;
    out[CST_OUT_MESH_LOSS_POWER] = a->p_mesh;
    out[CST_OUT_MESH_HEAT] = q_mesh;
    const int row = m->dmg_row;
    out[CST_OUT_OXIDATION_INDEX] = row ? m->row_ox : m->ox_index;
    out[CST_OUT_TIME_ABOVE_LIMIT] = row ? m->row_above_time : m->above_time;
    out[CST_OUT_DEGREE_SECONDS_ABOVE_LIMIT] = row ? m->row_above_ks : m->above_ks;
}

void model_outputs(cst_model *m, double t, const double *y, double *out)
{
    alg a;
    for (int i = 0; i < CST_NUM_OUTPUTS; i++)
        out[i] = NAN;
    if (model_eval(m, t, y, &a) != 0)
        return;
    const int gear = m->kin == CST_KIN_GEARBOX;
    out[CST_OUT_TIME] = t;
    out[CST_OUT_OMEGA_SUN] = a.wS;
    out[CST_OUT_OMEGA_CARRIER] = a.wC;
    out[CST_OUT_OMEGA_RING] = a.wR;
    out[CST_OUT_OMEGA_MOTOR] = a.wm + 0.0; /* no -0 in files */
    out[CST_OUT_TAU_SUN] = a.tau[0];
    out[CST_OUT_TAU_LOAD] = a.tau[1];
    out[CST_OUT_TAU_CLUTCH] = a.tau[2];
    out[CST_OUT_TAU_MOTOR] = a.tau_m;
    out[CST_OUT_MOTOR_CURRENT] = a.I_m;
    out[CST_OUT_MESH_FORCE] = a.F;
    out[CST_OUT_PRESSURE_COMMAND] = a.p_cmd;
    out[CST_OUT_PRESSURE] = a.p;
    out[CST_OUT_APPLIED_FORCE] = a.F_app;
    out[CST_OUT_FRICTION_COEFFICIENT] = a.mu;
    out[CST_OUT_CLUTCH_CAPACITY] = a.cap;
    out[CST_OUT_CLUTCH_POWER] = a.power;
    out[CST_OUT_DISC_TEMPERATURE] = a.T;
    out[CST_OUT_HTC] = a.h;
    out[CST_OUT_HTC_TABLE] = a.h_now;
    out[CST_OUT_HTC_LOOKUP_FORCE] = a.F_lk;
    out[CST_OUT_HTC_LOOKUP_SPEED] = a.n_lk;
    out[CST_OUT_AMBIENT_TEMPERATURE] = a.T_amb;
    out[CST_OUT_RING_SPEED_REFERENCE] = a.w_ref;
    out[CST_OUT_LOCKED] = (gear && m->m_ring == RING_LOCKED) ? 1.0 : 0.0;
    out[CST_OUT_CARRIER_STUCK] = m->m_car == CAR_STUCK ? 1.0 : 0.0;
    out[CST_OUT_CLUTCH_HEAT] = y[m->ix_Q];
    out[CST_OUT_COOLING_HEAT] = y[m->ix_Qcool];
    out[CST_OUT_INPUT_WORK] = gear ? y[m->ix_Win] : 0.0;
    out[CST_OUT_LOAD_WORK] = gear ? y[m->ix_Wload] : 0.0;
    out[CST_OUT_KINETIC_ENERGY] = gear ? gearbox_kinetic_energy(&m->gear, a.wS, a.wC, a.wR) : 0.0;
    model_cooling_outputs(m, y, &a, out);
}

double output_time(const cst_model *m, int row)
{
    const double to = m->out_t0 + row * m->out_dt;
    return to > m->out_end - 1e-9 * m->out_dt ? m->out_end : to;
}

/* ---- the solver's callbacks ------------------------------------------------------- */

/* An accepted piece [t0, t1]: the delay's history samples, the output rows
 * inside it, the peak. */
int model_on_step(void *ctx, const ros_work *w, double t0, double t1)
{
    cst_model *m = ctx;
    double *y = m->scratch;
    int rc;
    model_note_time(m, t1);
    if (m->has_delay) {
        /* samples at most h/4 and delay/16 apart, so that the interpolated
         * history refines with the steps; kinks and jumps of the table value
         * are events and get a sample of their own */
        const int n_in = (int)dmin(16.0, dmax(4.0, ceil((t1 - t0) / (m->delay / 16.0))));
        for (int i = 1; i <= n_in; i++) {
            const double s = i == n_in ? t1 : t0 + (t1 - t0) * i / n_in;
            if (!history_wants(&m->hist, s, 0))
                continue;
            /* the states before the quadratures alone: the HTC's drivers, like
             * every rate, read none of the quadratures (which trail them) */
            ros_dense_leading(w, s, w->n_dyn, y);
            if ((rc = model_record_htc(m, s, y, 0)))
                return rc;
        }
    }
    if (m->rows) {
        /* rows strictly inside the piece; a row at its end belongs to the next
         * piece, so that at a switch it shows the state after the switch (the
         * last row is written by cst_run) */
        const double eps = 1e-9 * m->out_dt;
        while (m->nrows < m->max_rows) {
            const double to = output_time(m, m->nrows);
            if (to >= t1 - eps)
                break;
            model_note_damage(m, w, t0, t1, to);
            ros_dense(w, to, y);
            double *row = m->rows + (size_t)m->nrows * CST_NUM_OUTPUTS;
            model_outputs(m, to, y, row);
            model_belt_row(m, m->nrows, to, y);
            if (m->stream || m->sump)
                model_note_oil_peaks(m, row[CST_OUT_OIL_OUTLET_TEMPERATURE],
                                     row[CST_OUT_SUMP_TEMPERATURE]);
            model_note_current(m, y);
            m->dmg_row = 0;
            m->nrows++;
        }
    }
    model_note_damage(m, w, t0, t1, NAN);
    ros_dense(w, t1, y);
    model_note_peak(m, t1, y[m->ix_T]);
    model_belt_note(m, t1, t0, y);
    model_note_current(m, y);
    if (m->stream || m->sump) {
        alg a;
        if ((rc = model_eval(m, t1, y, &a)))
            return rc;
        model_note_oil_peaks(m, a.T_out, m->sump ? a.T_s : a.T_in);
    }
    return 0;
}

static void set_anchor(void *ctx, double t)
{
    ((cst_model *)ctx)->anchor = t;
}

const char *model_state_name(const cst_model *m, int i)
{
    const int ix[] = {m->ix_wS, m->ix_wC, m->ix_wR, m->ix_Iring, m->ix_Imot, m->ix_p,
                      m->ix_T, m->ix_h, m->ix_Q, m->ix_Qcool, m->ix_Win, m->ix_Wload,
                      m->ix_Td, m->ix_Tpo, m->ix_Ts, m->ix_Qres, m->ix_Qcooler, m->ix_Qcase,
                      m->ix_Qmesh};
    static const char *const names[] = {
        "omega_sun", "omega_carrier", "omega_ring", "ring-speed PI integrator",
        "motor PI integrator", "pressure", "disc_temperature", "htc", "clutch_heat",
        "cooling_heat", "input_work", "load_work", "disc_core_temperature",
        "pack_oil_temperature", "sump_temperature", "reservoir_heat", "cooler_heat",
        "case_heat", "mesh_heat"};
    for (size_t k = 0; k < sizeof ix / sizeof ix[0]; k++)
        if (ix[k] == i)
            return names[k];
    return belt_state_name(m, i);
}

static const char *state_name(void *ctx, int i)
{
    return model_state_name(ctx, i);
}

const char *model_event_name(int k)
{
    static const char *const names[N_EV] = {
        "clutch lockup / breakaway", "belt stick / slip", "ring-speed controller limit",
        "motor controller limit", "piston touch point", "HTC rise / fall",
        "HTC table cell (force)", "HTC table cell (speed)", "disc temperature peak"};
    return k >= 0 && k < N_EV ? names[k] : "?";
}

static const char *event_name(void *ctx, int k)
{
    (void)ctx;
    return model_event_name(k);
}

int model_advance(cst_model *m, double t_target)
{
    ros_callbacks cb = {0};
    if (m->n_drives > 0) { /* the master and its followers in one vector (drives.c) */
        cb = drives_callbacks;
        cb.ctx = m;
        cb.n_events = N_EV * (1 + m->n_drives);
        const int rc = ros_advance(m->w, &cb, t_target);
        if (rc && m->err[0] == '\0')
            set_error(m, rc, "integration failed at t = %.9g s", m->w->t);
        return rc;
    }
    cb.ctx = m;
    cb.rhs = model_rhs;
    cb.n_events = N_EV;
    cb.events = model_events_cb;
    cb.on_event = model_on_event;
    cb.on_step = model_on_step;
    cb.next_breakpoint = model_next_breakpoint;
    cb.on_breakpoint = model_on_breakpoint;
    cb.set_anchor = set_anchor;
    cb.state_name = state_name;
    cb.event_name = event_name;
    if (!m->jac_differences && model_jacobian_covered(m))
        cb.jacobian = model_jacobian_cb;
    if (m->ix_belt >= 0 && m->w->ml >= 0) {
        /* the band is the belt's alone (the cooling's states are in the border):
         * its Jacobian from belt.c, and its quadratures' rows */
        cb.rhs_border = rhs_border;
        cb.band_jacobian = band_jacobian;
        cb.quad_jacobian = quad_jacobian;
    }
    const int rc = ros_advance(m->w, &cb, t_target);
    if (rc && m->err[0] == '\0')
        set_error(m, rc, "integration failed at t = %.9g s", m->w->t);
    return rc;
}

/*
 * The conveyor belt behind the drive pulley (belt.c): its constants from the
 * belt data (DIN 22101) and the rigid load they give at the carrier.
 * docs/model.md section 11 has the equations and their sources.
 */
#ifndef CST_BELT_H
#define CST_BELT_H

typedef struct belt_line {
    int drives;                   /* identical drives on the drive pulley */
    double L, r;                  /* strand length, pulley radius [m] */
    double sin_d, cos_d;          /* incline of the strands */
    double m_carry, m_return;     /* moving mass per metre of each strand [kg/m] */
    double R_carry, R_return;     /* running resistance per metre (main + secondary) [N/m] */
    double G_carry, G_return;     /* gravity along the strand per metre, braking forward [N/m] */
    double kv;                    /* speed resistance per metre of strand [N s/m^2] */
    double kb;                    /* static over running resistance */
    double T0;                    /* take-up tension on each side of the tail pulley [N] */
    double J_tail, J_drive;       /* pulley inertias [kg m^2] */
    /* the whole belt */
    double mass, F_run, F_grav;   /* moving mass (pulleys reduced), running and lift resistance */
    double F_speed;               /* total speed resistance per belt speed [N s/m] */
    double slip_limit;            /* e^(mu theta) */
    double sag_carry, sag_return; /* minimum tensions for the admissible sag [N] */
    double v_nominal;             /* belt speed at lockup [m/s] */
    double T_steady;              /* largest tension in steady running at v_nominal [N] */
} belt_line;

void belt_setup(belt_line *b, const double *p, double w_carrier_nominal);
void belt_rigid_load(const belt_line *b, double *inertia, double *coulomb, double *viscous,
                     double *gravity, double *breakaway);

#endif

/*
 * What the C test programs of the core share: reporting in the manner of TAP
 * ("ok - ..." / "not ok - ..." per check, '#' for diagnostics, a final
 * "# N checks, M failed"), and the built-in configurations of the Python
 * package (cst-example with cst-start and gear-ramp, ivanovic2009 with
 * thermal-step), set up by hand in SI units so that the tests need nothing but
 * the C sources.
 */
#include "test_support.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- reporting ----------------------------------------------------------- */

static int n_checks, n_failed; /* of this test program */

int check(int ok, const char *fmt, ...)
{
    va_list ap;
    n_checks++;
    if (!ok)
        n_failed++;
    printf("%s - ", ok ? "ok" : "not ok");
    va_start(ap, fmt);
    vprintf(fmt, ap);
    va_end(ap);
    printf("\n");
    fflush(stdout);
    return ok;
}

void note(const char *fmt, ...)
{
    va_list ap;
    printf("# ");
    va_start(ap, fmt);
    vprintf(fmt, ap);
    va_end(ap);
    printf("\n");
}

void die(const char *fmt, ...)
{
    va_list ap;
    fflush(stdout);
    fprintf(stderr, "test_core: ");
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fprintf(stderr, "\n");
    abort();
}

int contains(const char *s, const char *part)
{
    return s && strstr(s, part) != NULL;
}

void *xmalloc(size_t size)
{
    void *p = malloc(size > 0 ? size : 1);
    if (!p)
        die("out of memory (%zu bytes)", size);
    return p;
}

/* ---- configurations -------------------------------------------------------- */

/* Set a parameter by its dotted name; an unknown name is a bug in this file. */
void set(cst_model *m, const char *name, double value)
{
    const int id = cst_param_index(name);
    if (id < 0)
        die("unknown parameter name '%s'", name);
    if (cst_set_param(m, id, value) != 0)
        die("cst_set_param(%s) failed: %s", name, cst_last_error(m));
}

void set_signal(cst_model *m, int sig, int n, const double *t, const double *v)
{
    if (cst_set_signal(m, sig, n, t, v, CST_INTERP_LINEAR) != 0)
        die("cst_set_signal(%s) failed: %s", cst_signal_name(sig), cst_last_error(m));
}

/* The illustrative HTC map: h = 375 sqrt((n + 5) / 30) (1.3 - 0.025 F) W/m^2K
 * with F in kN and n in rpm, tabulated at F = 0, 3, ..., 18 kN and
 * n = 0, 5, 10, 25, 50, 100, 200 rpm; passed to the core in N and rad/s. */
static void set_htc_map(cst_model *m)
{
    enum { NF = 7, NN = 7 };
    static const double n_rpm[NN] = {0.0, 5.0, 10.0, 25.0, 50.0, 100.0, 200.0};
    double force[NF], speed[NN], values[NF * NN];
    for (int i = 0; i < NF; i++)
        force[i] = 3.0e3 * i;
    for (int j = 0; j < NN; j++)
        speed[j] = n_rpm[j] * RPM;
    for (int i = 0; i < NF; i++)
        for (int j = 0; j < NN; j++)
            values[i * NN + j] =
                375.0 * sqrt((n_rpm[j] + 5.0) / 30.0) * (1.3 - 0.025 * (3.0 * i));
    if (cst_set_htc_table(m, NF, force, NN, speed, values) != 0)
        die("cst_set_htc_table failed: %s", cst_last_error(m));
}

/* parameter set cst-example */
static void set_cst_example(cst_model *m)
{
    set(m, "gearbox.sun_teeth", 24);
    set(m, "gearbox.ring_teeth", 96);
    set(m, "gearbox.input_gear_teeth", 25);
    set(m, "gearbox.secondary_gear_teeth", 79);
    set(m, "gearbox.ring_radius", 0.48);
    set(m, "gearbox.sun_inertia", 6.0);
    set(m, "gearbox.carrier_inertia", 80.0);
    set(m, "gearbox.ring_inertia", 60.0);

    set(m, "clutch.outer_radius", 0.42);
    set(m, "clutch.inner_radius", 0.30);
    set(m, "clutch.friction_surfaces", 24);
    set(m, "clutch.separator_discs", 12);
    set(m, "clutch.piston_area", 0.020);
    set(m, "clutch.return_spring_force", 15e3);
    set(m, "clutch.friction_slope", -1.35e-4);
    set(m, "clutch.friction_offset", 0.12);
    set(m, "clutch.slip_smoothing", 0.05);
    set(m, "clutch.viscous_drag", NAN); /* from the oil data */
    set(m, "clutch.oil_viscosity", 68e-6);
    set(m, "clutch.oil_density", 870.0);
    set(m, "clutch.plate_clearance", 0.6e-3);
    set(m, "clutch.lockup_model", CST_LOCKUP_STICK_SLIP);
    set(m, "clutch.lockup_tolerance", 1e-3);

    set(m, "thermal.separator_thickness", 4e-3);
    set(m, "thermal.separator_density", 7850.0);
    set(m, "thermal.separator_heat_capacity", 460.0);
    set(m, "thermal.ambient_temperature", 40.0);
    set(m, "thermal.htc", NAN); /* the table */
    set_htc_map(m);
    set(m, "thermal.htc_map_scaling", CST_HTC_MAP_EQUIVALENT);
    set(m, "thermal.htc_delay", 2.0);
    set(m, "thermal.htc_rise_time", 1.0);
    set(m, "thermal.htc_fall_time", 2.5);

    set(m, "actuator.supply_pressure", 69e5);
    set(m, "actuator.time_constant", 0.3);

    set(m, "controller.pressure_kp", 25e5); /* 25 bar*s/rad */
    set(m, "controller.pressure_ki", 6e5);  /* 6 bar/rad */
    set(m, "controller.fill_time", 1.0);
    set(m, "controller.fill_pressure", 7e5);
    set(m, "controller.ramp_start", 5.0);
    set(m, "controller.ramp_time", 60.0);
    set(m, "controller.lockup_pressure", NAN); /* the supply pressure */
    set(m, "controller.torque_kp", 500.0);
    set(m, "controller.torque_ki", 500.0);
    set(m, "controller.max_clutch_torque", 120e3);

    set(m, "motor.model", CST_MOTOR_PI);
    set(m, "motor.speed", 1490.0 * RPM);
    set(m, "motor.inertia", 20.0);
    set(m, "motor.speed_kp", 600.0);
    set(m, "motor.speed_ki", 3000.0);
    set(m, "motor.torque_limit", 7.7e3);

    set(m, "load.model", CST_LOAD_CONVEYOR);
    set(m, "load.inertia", 62500.0);
    set(m, "load.coulomb_torque", 40e3);
    set(m, "load.viscous_coefficient", 506.0);
    set(m, "load.gravity_torque", 0.0);
    set(m, "load.breakaway_torque", 52e3);
}

/* parameter set ivanovic2009 (the small validation clutch) */
static void set_ivanovic2009(cst_model *m)
{
    set(m, "clutch.outer_radius", 0.0628);
    set(m, "clutch.inner_radius", 0.0318);
    set(m, "clutch.friction_surfaces", 2);
    set(m, "clutch.separator_discs", 2);
    set(m, "clutch.friction_slope", -1.35e-4);
    set(m, "clutch.friction_offset", 0.12);
    set(m, "clutch.viscous_drag", 0.0);
    set(m, "clutch.lockup_model", CST_LOCKUP_STICK_SLIP);

    set(m, "thermal.separator_thickness", 2e-3);
    set(m, "thermal.separator_density", 7850.0);
    set(m, "thermal.separator_heat_capacity", 450.0);
    set(m, "thermal.ambient_temperature", 32.0);
    set(m, "thermal.htc", NAN);
    set_htc_map(m);
    set(m, "thermal.htc_map_scaling", CST_HTC_MAP_RAW);
    set(m, "thermal.htc_delay", 2.0);
    set(m, "thermal.htc_rise_time", 1.0);
    set(m, "thermal.htc_fall_time", 2.5);
}

const scenario SCENARIOS[N_SCENARIOS] = {
    {"cst-start", 300.0, 0.1, 1},
    {"gear-ramp", 60.0, 0.05, 1},
    {"thermal-step", 240.0, 0.1, 0},
};

/* Set up a scenario on a fresh model (not initialised).  clutch_torque > 0
 * replaces the prescribed 130 N*m of thermal-step. */
cst_model *make_scenario(int which, double clutch_torque)
{
    cst_model *m = cst_create();
    if (!m)
        die("cst_create failed");
    switch (which) {
    case CST_START:
        set_cst_example(m);
        set(m, "scenario.kinematics", CST_KIN_GEARBOX);
        set(m, "scenario.clutch_control", CST_CTRL_PRESSURE_PI);
        break;
    case GEAR_RAMP:
        set_cst_example(m);
        set(m, "scenario.kinematics", CST_KIN_GEARBOX);
        set(m, "scenario.clutch_control", CST_CTRL_TORQUE_PI);
        set(m, "motor.model", CST_MOTOR_SPEED_SOURCE);
        set(m, "load.model", CST_LOAD_TORQUE);
        set(m, "load.torque", 400.0);
        set(m, "load.inertia", 0.0);
        set(m, "controller.ramp_start", 15.0);
        set(m, "controller.ramp_time", 25.0);
        break;
    case THERMAL_STEP: {
        set_ivanovic2009(m);
        set(m, "scenario.kinematics", CST_KIN_PRESCRIBED_SLIP);
        set(m, "scenario.clutch_control", CST_CTRL_PRESCRIBED_TORQUE);
        const double ts[4] = {0.0, 120.0, 120.0, 240.0};
        const double ws[4] = {25.0 * RPM, 25.0 * RPM, 10.0 * RPM, 10.0 * RPM};
        const double t0[1] = {0.0};
        const double torque[1] = {clutch_torque > 0.0 ? clutch_torque : 130.0};
        const double force[1] = {12e3};
        set_signal(m, CST_SIG_SLIP_SPEED, 4, ts, ws);
        set_signal(m, CST_SIG_CLUTCH_TORQUE, 1, t0, torque);
        set_signal(m, CST_SIG_APPLIED_FORCE, 1, t0, force);
        break;
    }
    default:
        die("no scenario %d", which);
    }
    if (cst_set_solver(m, 1e-6, 0.0, 0.0) != 0)
        die("cst_set_solver failed: %s", cst_last_error(m));
    return m;
}

int rows_needed(const scenario *s)
{
    return (int)floor(s->t_end / s->dt_out + 1e-9) + 2;
}

void run_model(cst_model *m, const scenario *s, result *r)
{
    memset(r, 0, sizeof *r);
    const int cap = rows_needed(s);
    r->rows = xmalloc((size_t)cap * NOUT * sizeof(double));
    r->rc = cst_initialize(m, 0.0);
    if (r->rc == 0)
        r->rc = cst_run(m, s->t_end, s->dt_out, r->rows, cap, &r->n_rows);
    snprintf(r->err, sizeof r->err, "%s", cst_last_error(m));
    if (r->rc == 0 && cst_get_summary(m, &r->summary) != 0)
        r->rc = -100;
    r->n_events = cst_event_count(m);
    for (int i = 0; i < r->n_events && i < 64; i++)
        cst_event_get(m, i, &r->ev_t[i], &r->ev_k[i]);
}

void run_scenario(int which, result *r)
{
    cst_model *m = make_scenario(which, 0.0);
    run_model(m, &SCENARIOS[which], r);
    cst_free(m);
}

/* bit-for-bit equality of two runs (rows, summary and event log) */
int same_result(const result *a, const result *b)
{
    if (a->rc != b->rc || a->n_rows != b->n_rows || a->n_events != b->n_events)
        return 0;
    if (memcmp(a->rows, b->rows, (size_t)a->n_rows * NOUT * sizeof(double)) != 0)
        return 0;
    if (memcmp(&a->summary, &b->summary, sizeof a->summary) != 0)
        return 0;
    const int ne = a->n_events < 64 ? a->n_events : 64;
    return memcmp(a->ev_t, b->ev_t, (size_t)ne * sizeof(double)) == 0 &&
           memcmp(a->ev_k, b->ev_k, (size_t)ne * sizeof(int)) == 0;
}

int test_summary(void)
{
    printf("# %d checks, %d failed\n", n_checks, n_failed);
    return n_failed == 0 ? 0 : 1;
}

double max3(double a, double b, double c)
{
    return fmax(fmax(fabs(a), fabs(b)), fabs(c));
}

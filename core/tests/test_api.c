/*
 * Tests of the core's tables (parameters, enumerations, tunability, derived
 * quantities) and of its error paths: calls at the wrong time, bad
 * parameters (every fault reported at once), signals, non-finite states.
 * Part of the test program of test_core.c.
 */
#include "test_support.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- error paths ---------------------------------------------------------------- */


static int count_lines(const char *s)
{
    int n = 0;
    for (; *s; s++)
        n += *s == '\n';
    return n;
}

/* number of lines of buf that start with "key<TAB>" */
static int lines_starting_with(const char *buf, const char *key)
{
    const size_t k = strlen(key);
    int n = 0;
    for (const char *line = buf; *line;) {
        const size_t len = strcspn(line, "\n");
        if (len > k && strncmp(line, key, k) == 0 && line[k] == '\t')
            n++;
        line += len + (line[len] == '\n');
    }
    return n;
}

void test_api_tables(void)
{
    int round_trip = 1;
    for (int i = 0; i < cst_param_count(); i++)
        if (cst_param_index(cst_param_name(i)) != i)
            round_trip = 0;
    check(round_trip && cst_param_count() == CST_NUM_PARAMS,
          "api: every parameter name maps back to its index (%d parameters)", cst_param_count());
    check(cst_param_index("gearbox.no_such_thing") == -1 && cst_param_index(NULL) == -1 &&
              cst_param_name(-1) == NULL && cst_param_name(CST_NUM_PARAMS) == NULL,
          "api: unknown parameter names and ids are refused");
    cst_model *m = cst_create();
    check(cst_set_param(m, CST_NUM_PARAMS, 1.0) == CST_E_RANGE && cst_last_error(m)[0] != '\0',
          "api: cst_set_param with an id out of range returns CST_E_RANGE with a message");
    const double t[1] = {0.0}, v[1] = {1.0};
    check(cst_set_signal(m, CST_NUM_SIGNALS, 1, t, v, CST_INTERP_LINEAR) == CST_E_RANGE,
          "api: cst_set_signal with a signal id out of range returns CST_E_RANGE");
    cst_free(m);
}

/* The C enum constants of cstsim.h are the codes of the words in the words
 * column of cstsim_params.def, every word has a constant, and the check
 * column of an enumerated parameter follows from its word count. */
void test_enum_words(void)
{
    static const struct {
        const char *param;
        int code;
        const char *word;
    } constants[] = {
        {"clutch.lockup_model", CST_LOCKUP_SWITCH, "switch"},
        {"clutch.lockup_model", CST_LOCKUP_STICK_SLIP, "stick-slip"},
        {"thermal.htc_map_scaling", CST_HTC_MAP_RAW, "raw"},
        {"thermal.htc_map_scaling", CST_HTC_MAP_EQUIVALENT, "equivalent"},
        {"motor.model", CST_MOTOR_SPEED_SOURCE, "speed-source"},
        {"motor.model", CST_MOTOR_PI, "pi"},
        {"motor.model", CST_MOTOR_TORQUE, "torque"},
        {"motor.model", CST_MOTOR_INDUCTION, "induction"},
        {"motor.curve", CST_MOTOR_CURVE_KLOSS, "kloss"},
        {"motor.curve", CST_MOTOR_CURVE_TABLE, "table"},
        {"load.model", CST_LOAD_TORQUE, "torque"},
        {"load.model", CST_LOAD_CONVEYOR, "conveyor"},
        {"load.model", CST_LOAD_BELT, "belt"},
        {"belt.takeup", CST_TAKEUP_GRAVITY, "gravity"},
        {"belt.takeup", CST_TAKEUP_FIXED, "fixed"},
        {"drive.position", CST_DRIVE_HEAD, "head"},
        {"drive.position", CST_DRIVE_TAIL, "tail"},
        {"drive.position", CST_DRIVE_CARRY, "carry"},
        {"scenario.kinematics", CST_KIN_GEARBOX, "gearbox"},
        {"scenario.kinematics", CST_KIN_PRESCRIBED_SLIP, "prescribed-slip"},
        {"scenario.clutch_control", CST_CTRL_PRESCRIBED_TORQUE, "prescribed-torque"},
        {"scenario.clutch_control", CST_CTRL_PRESCRIBED_FORCE, "prescribed-force"},
        {"scenario.clutch_control", CST_CTRL_TORQUE_PI, "torque-pi"},
        {"scenario.clutch_control", CST_CTRL_PRESSURE_PI, "pressure-pi"},
        {"scenario.clutch_control", CST_CTRL_PRESSURE_COMMAND, "pressure-command"},
        {"thermal.htc_model", CST_HTC_THESIS, "thesis"},
        {"thermal.htc_model", CST_HTC_GROOVE_FLOW, "groove-flow"},
        {"thermal.effectiveness_limit", CST_LIMIT_AUTO, "auto"},
        {"thermal.effectiveness_limit", CST_LIMIT_ON, "true"},
        {"thermal.effectiveness_limit", CST_LIMIT_OFF, "false"},
        {"thermal.pack_model", CST_PACK_LUMPED, "lumped"},
        {"thermal.pack_model", CST_PACK_THREE_NODE, "three-node"},
        {"cooler.coolant", CST_COOLANT_NONE, "none"},
        {"cooler.coolant", CST_COOLANT_WATER, "water"},
        {"cooler.coolant", CST_COOLANT_AIR, "air"},
        {"cooler.arrangement", CST_COOLER_COUNTERFLOW, "counterflow"},
        {"cooler.arrangement", CST_COOLER_CROSSFLOW, "crossflow"},
        {"controller.ramp_shape", CST_RAMP_LINEAR, "linear"},
        {"controller.ramp_shape", CST_RAMP_S_CURVE, "s-curve"},
    };
    enum { N_CONST = sizeof constants / sizeof constants[0] };
    int agree = 1;
    for (int i = 0; i < N_CONST; i++) {
        const int id = cst_param_index(constants[i].param);
        const char *w = cst_param_word(id, constants[i].code);
        if (id < 0 || !w || strcmp(w, constants[i].word) != 0 ||
            cst_param_word_code(id, constants[i].word) != constants[i].code) {
            note("%s: code %d is \"%s\" in the table, \"%s\" in cstsim.h", constants[i].param,
                 constants[i].code, w ? w : "(none)", constants[i].word);
            agree = 0;
        }
    }
    check(agree, "enumerations: the %d C constants are the codes of their words in the table",
          N_CONST);
    int every = 1, n_enums = 0;
    for (int id = 0; id < CST_NUM_PARAMS; id++) {
        const int n = cst_param_word_count(id);
        int listed = 0;
        for (int i = 0; i < N_CONST; i++)
            listed += cst_param_index(constants[i].param) == id;
        n_enums += n > 0;
        const double def = cst_param_default(id);
        const int enum_check = cst_param_check(id) >= CST_CHECK_ENUM(0);
        if (listed != n || enum_check != (n > 0) ||
            (n > 0 && (cst_param_check(id) != CST_CHECK_ENUM(n) || cst_param_tunable(id) ||
                       !(def >= 0.0 && def < n && def == floor(def))))) {
            note("%s: %d words, %d C constants, check %d, tunable %d, default %g",
                 cst_param_name(id), n, listed, cst_param_check(id), cst_param_tunable(id), def);
            every = 0;
        }
    }
    int n_listed = 0; /* the parameters the constants above name */
    for (int i = 0; i < N_CONST; i++)
        n_listed += i == 0 || strcmp(constants[i].param, constants[i - 1].param) != 0;
    check(every && n_enums == n_listed,
          "enumerations: every word has a C constant, the check is CST_CHECK_ENUM(word count), "
          "the default is a code and the parameter is fixed (%d enumerated parameters)",
          n_enums);
    const int lockup = cst_param_index("clutch.lockup_model");
    check(cst_param_word(lockup, -1) == NULL && cst_param_word(lockup, 2) == NULL &&
              cst_param_word(-1, 0) == NULL && cst_param_word_count(CST_NUM_PARAMS) == 0 &&
              cst_param_word_code(lockup, "Switch") == -1 &&
              cst_param_word_code(lockup, NULL) == -1 &&
              cst_param_word_count(cst_param_index("clutch.friction_slope")) == 0,
          "enumerations: codes and words out of range, unknown words and plain parameters "
          "have no word");
}

/* The tunable column: what may change during a run, and cst_tune_param
 * following it. */
void test_tunable(void)
{
    const int slope = cst_param_index("clutch.friction_slope");
    const int radius = cst_param_index("gearbox.ring_radius");
    check(cst_param_tunable(slope) && cst_param_tunable(cst_param_index("thermal.htc_scale")) &&
              !cst_param_tunable(radius) &&
              !cst_param_tunable(cst_param_index("thermal.htc_delay")) &&
              !cst_param_tunable(-1) && !cst_param_tunable(CST_NUM_PARAMS),
          "tunable: the friction slope and HTC scale may change during a run, the ring radius "
          "and the HTC delay may not");
    cst_model *m = make_scenario(GEAR_RAMP, 0.0);
    if (cst_initialize(m, 0.0) != 0)
        die("gear-ramp does not initialise: %s", cst_last_error(m));
    const int refused = cst_tune_param(m, radius, 0.5);
    const int refused_ok = refused == CST_E_STATE && contains(cst_last_error(m), "ring_radius");
    check(refused_ok && cst_tune_param(m, slope, -1.2e-4) == 0 &&
              cst_get_param(m, slope) == -1.2e-4 && cst_get_param(m, radius) == 0.48,
          "tunable: cst_tune_param refuses a fixed parameter during a run and takes a tunable "
          "one");
    cst_free(m);
}

/* Derived quantities: the table, values worked out here from cst-example's and
 * ivanovic2009's numbers (relative 1e-12: the same formulas, rounded in
 * another order), NaN where the configuration has no use for one, and the
 * update after a tuned parameter. */
static int near(double got, double want)
{
    return fabs(got - want) <= 1e-12 * fabs(want);
}

void test_derived(void)
{
    int named = cst_derived_count() == CST_NUM_DERIVED && cst_derived_name(-1) == NULL &&
                cst_derived_name(CST_NUM_DERIVED) == NULL;
    for (int i = 0; i < cst_derived_count(); i++)
        named &= cst_derived_name(i) && cst_derived_unit(i) && cst_derived_description(i) &&
                 cst_derived_description(i)[0] != '\0';
    check(named, "derived: %d quantities, each with a name, a unit and a description",
          cst_derived_count());

    double d[CST_NUM_DERIVED];
    cst_model *m = make_scenario(CST_START, 0.0);
    check(cst_get_derived(m, d) == CST_E_STATE, "derived: asked before cst_initialize: CST_E_STATE");
    if (cst_initialize(m, 0.0) != 0 || cst_get_derived(m, d) != 0)
        die("cst-start: %s", cst_last_error(m));
    const double ro = 0.42, ri = 0.30, rpm = 2.0 * CST_PI / 60.0;
    const double area = CST_PI * (ro * ro - ri * ri);
    const double r_e = 2.0 / 3.0 * (ro * ro * ro - ri * ri * ri) / (ro * ro - ri * ri);
    const double n12 = 79.0 / 25.0, alpha = 24.0 / 96.0;
    const double beta = 24.0 * 68e-6 * 870.0 * area * 0.36 * 0.36 / 0.6e-3; /* Eqs. 4.7, 4.8 */
    check(near(d[CST_D_EFFECTIVE_RADIUS], r_e) && near(d[CST_D_FRICTION_AREA], area) &&
              near(d[CST_D_FRICTION_ARM], 24.0 * r_e) && near(d[CST_D_VISCOUS_DRAG], beta),
          "derived: cst-start clutch: R_e %.9g m, area %.9g m^2, arm %.9g m, beta_v %.6g N m s",
          d[CST_D_EFFECTIVE_RADIUS], d[CST_D_FRICTION_AREA], d[CST_D_FRICTION_ARM],
          d[CST_D_VISCOUS_DRAG]);
    check(near(d[CST_D_SEPARATOR_VOLUME], area * 4e-3) &&
              near(d[CST_D_DISC_HEAT_CAPACITY], 7850.0 * area * 4e-3 * 460.0) &&
              near(d[CST_D_TOUCH_POINT_PRESSURE], 15e3 / 0.020) &&
              d[CST_D_LOCKUP_PRESSURE] == 69e5,
          "derived: cst-start disc %.6g J/K, touch point %.6g Pa, lockup pressure %.6g Pa "
          "(the supply)",
          d[CST_D_DISC_HEAT_CAPACITY], d[CST_D_TOUCH_POINT_PRESSURE], d[CST_D_LOCKUP_PRESSURE]);
    check(near(d[CST_D_INPUT_RATIO], n12) && near(d[CST_D_GEAR_RATIO], alpha) &&
              near(d[CST_D_SUN_RADIUS], 0.12) &&
              near(d[CST_D_SUN_SIDE_INERTIA], 6.0 + 20.0 * n12 * n12) &&
              near(d[CST_D_CARRIER_SIDE_INERTIA], 80.0 + 62500.0) &&
              near(d[CST_D_FREE_RING_SPEED], alpha * 1490.0 * rpm / n12) &&
              near(d[CST_D_CLUTCH_TORQUE_RATIO], n12 / alpha) &&
              near(d[CST_D_LOAD_TORQUE_RATIO], n12 * (1.0 + 1.0 / alpha)),
          "derived: cst-start gearbox: N2/N1 %.6g, alpha %.6g, free ring speed %.6g rad/s, "
          "Theta_clutch %.6g, Theta_load %.6g",
          d[CST_D_INPUT_RATIO], d[CST_D_GEAR_RATIO], d[CST_D_FREE_RING_SPEED],
          d[CST_D_CLUTCH_TORQUE_RATIO], d[CST_D_LOAD_TORQUE_RATIO]);
    if (cst_tune_param(m, cst_param_index("clutch.friction_surfaces"), 20.0) != 0 ||
        cst_get_derived(m, d) != 0)
        die("tuning the friction surfaces: %s", cst_last_error(m));
    check(near(d[CST_D_FRICTION_ARM], 20.0 * r_e),
          "derived: the friction arm follows a tuned number of friction surfaces");
    cst_free(m);

    m = make_scenario(GEAR_RAMP, 0.0);
    if (cst_initialize(m, 0.0) != 0 || cst_get_derived(m, d) != 0)
        die("gear-ramp: %s", cst_last_error(m));
    check(isnan(d[CST_D_TOUCH_POINT_PRESSURE]) && isnan(d[CST_D_LOCKUP_PRESSURE]) &&
              near(d[CST_D_CARRIER_SIDE_INERTIA], 80.0),
          "derived: gear-ramp (torque PI): no touch point or lockup pressure, J_C alone");
    cst_free(m);

    m = make_scenario(THERMAL_STEP, 0.0);
    if (cst_initialize(m, 0.0) != 0 || cst_get_derived(m, d) != 0)
        die("thermal-step: %s", cst_last_error(m));
    const double ro2 = 0.0628, ri2 = 0.0318;
    int no_gear = 1;
    for (int i = CST_D_INPUT_RATIO; i <= CST_D_LOAD_TORQUE_RATIO; i++) /* the table's gearbox part */
        no_gear &= isnan(d[i]);
    check(no_gear && isnan(d[CST_D_FRICTION_ARM]) && d[CST_D_VISCOUS_DRAG] == 0.0 &&
              near(d[CST_D_EFFECTIVE_RADIUS],
                   2.0 / 3.0 * (ro2 * ro2 * ro2 - ri2 * ri2 * ri2) / (ro2 * ro2 - ri2 * ri2)),
          "derived: thermal-step (prescribed slip and torque): R_e %.9g m, no gearbox "
          "quantities, no friction arm",
          d[CST_D_EFFECTIVE_RADIUS]);
    cst_free(m);
}

void test_not_initialized(void)
{
    cst_model *m = make_scenario(CST_START, 0.0);
    double rows[4 * NOUT], out[NOUT];
    int n = -1;
    int rc = cst_run(m, 1.0, 0.5, rows, 4, &n);
    check(rc == CST_E_STATE && cst_last_error(m)[0] != '\0',
          "state: cst_run before cst_initialize returns CST_E_STATE (%d) with a message: \"%s\"",
          rc, cst_last_error(m));
    rc = cst_advance(m, 1.0);
    check(rc == CST_E_STATE && contains(cst_last_error(m), "initialize"),
          "state: cst_advance before cst_initialize returns CST_E_STATE with a message");
    cst_summary s;
    check(cst_get_outputs(m, out) == CST_E_STATE && cst_get_summary(m, &s) == CST_E_STATE &&
              isnan(cst_get_time(m)) && cst_state_count(m) == 0,
          "state: outputs, summary, time and state count are refused before cst_initialize");

    /* after a successful initialise: a parameter change invalidates it */
    if (cst_initialize(m, 0.0) != 0)
        die("initialize: %s", cst_last_error(m));
    set(m, "gearbox.ring_inertia", 61.0);
    rc = cst_run(m, 1.0, 0.5, rows, 4, &n);
    check(rc == CST_E_STATE,
          "state: cst_run after cst_set_param without a new cst_initialize returns CST_E_STATE");

    /* run-time argument errors */
    if (cst_initialize(m, 0.0) != 0)
        die("initialize: %s", cst_last_error(m));
    rc = cst_run(m, 1.0, 0.1, rows, 4, &n);
    check(rc == CST_E_RANGE && cst_last_error(m)[0] != '\0',
          "state: cst_run with a too small row buffer returns CST_E_RANGE: \"%s\"",
          cst_last_error(m));
    rc = cst_advance(m, 0.5);
    int rc2 = cst_advance(m, 0.25);
    check(rc == 0 && rc2 == CST_E_PARAM && contains(cst_last_error(m), "backwards"),
          "state: cst_advance backwards in time returns CST_E_PARAM: \"%s\"", cst_last_error(m));
    rc = cst_run(m, 0.5, 0.1, rows, 4, &n);
    check(rc == CST_E_PARAM, "state: cst_run to the current time returns CST_E_PARAM");
    cst_free(m);
}

/* The row count of cst_run when t_end is not a multiple of dt_out, with a
 * buffer of exactly that many rows. */
void test_rows(void)
{
    enum { N = 12 }; /* 0, 0.1, ..., 1.0 and 1.05 */
    double rows[N * NOUT];
    int n = 0;
    cst_model *m = make_scenario(GEAR_RAMP, 0.0);
    int rc = cst_initialize(m, 0.0);
    if (rc == 0)
        rc = cst_run(m, 1.05, 0.1, rows, N, &n);
    int spaced = rc == 0 && n == N;
    for (int i = 0; spaced && i < N - 1; i++)
        spaced = fabs(rows[(size_t)i * NOUT + CST_OUT_TIME] - 0.1 * i) <= 1e-12;
    check(spaced && rows[(size_t)(N - 1) * NOUT + CST_OUT_TIME] == 1.05,
          "rows: cst_run to 1.05 s every 0.1 s fills exactly %d rows, the last at 1.05 s "
          "(rc %d, %d rows)",
          N, rc, n);
    /* a second cst_run continues from where the first stopped */
    rc = cst_run(m, 2.0, 0.5, rows, N, &n);
    check(rc == 0 && n == 3 && rows[CST_OUT_TIME] == 1.05 &&
              rows[2 * NOUT + CST_OUT_TIME] == 2.0,
          "rows: a second cst_run starts at the current time (rc %d, %d rows)", rc, n);
    cst_free(m);
}

/* A replay's model: the pressure-driven clutch on a prescribed slip, both
 * sampled every dt as a log is (every sample a breakpoint): two engagements,
 * the first locking up, the second slipping to the end. */
static cst_model *sampled_replay(double dt, int *n_samples)
{
    cst_model *m = make_scenario(CST_START, 0.0);
    set(m, "scenario.kinematics", CST_KIN_PRESCRIBED_SLIP);
    set(m, "scenario.clutch_control", CST_CTRL_PRESSURE_COMMAND);
    set(m, "actuator.time_constant", 0.0);
    const int n = (int)floor(200.0 / dt + 1e-9) + 1;
    double *t = xmalloc((size_t)n * sizeof(double)), *w = xmalloc((size_t)n * sizeof(double));
    double *p = xmalloc((size_t)n * sizeof(double));
    for (int i = 0; i < n; i++) {
        const double ti = i * dt;
        t[i] = ti;
        const int on = (ti >= 20.0 && ti < 90.0) || ti >= 130.0;
        const double since = ti >= 130.0 ? ti - 130.0 : ti - 20.0;
        p[i] = on ? fmin(1.0, since / 5.0) * (ti >= 130.0 ? 8e5 : 20e5) : 0.0;
        w[i] = on ? fmax(ti >= 130.0 ? 40.0 : 0.0, 100.0 - 100.0 * since / 30.0) : 100.0;
    }
    set_signal(m, CST_SIG_SLIP_SPEED, n, t, w);
    set_signal(m, CST_SIG_PRESSURE_COMMAND, n, t, p);
    free(t);
    free(w);
    free(p);
    *n_samples = n;
    return m;
}

/* Run m (set up, not initialised) as s says, in pieces of `piece` seconds of
 * t_until; the number of pieces in *count. */
static void run_in_pieces(cst_model *m, const scenario *s, double piece, result *r, int *count)
{
    memset(r, 0, sizeof *r);
    const int cap = rows_needed(s);
    r->rows = xmalloc((size_t)cap * NOUT * sizeof(double));
    r->rc = cst_initialize(m, 0.0);
    if (r->rc == 0)
        r->rc = cst_run_begin(m, s->t_end, s->dt_out, r->rows, cap);
    int done = r->rc != 0, written = 1;
    *count = 0;
    for (double until = piece; !done; until += piece) {
        r->rc = cst_run_piece(m, until, &r->n_rows, &done);
        if (r->n_rows < written) /* rows once written stay */
            r->rc = -101;
        written = r->n_rows;
        ++*count;
    }
    snprintf(r->err, sizeof r->err, "%s", cst_last_error(m));
    if (r->rc == 0 && cst_get_summary(m, &r->summary) != 0)
        r->rc = -100;
    r->n_events = cst_event_count(m);
    for (int i = 0; i < r->n_events && i < 64; i++)
        cst_event_get(m, i, &r->ev_t[i], &r->ev_k[i]);
}

/* cst_run_begin and cst_run_piece give one cst_run's rows, summary and events
 * bit for bit, whatever the pieces: on a sampled replay (every sample a
 * breakpoint) and on cst-start (few breakpoints, many state events). */
void test_run_pieces(const result *solo)
{
    const double dt = 0.25;
    int n_samples;
    result whole;
    cst_model *m = sampled_replay(dt, &n_samples);
    const scenario s = {"sampled-replay", 200.0, dt, 0};
    run_model(m, &s, &whole);
    cst_free(m);
    const double pieces[] = {0.3, 7.3, 61.0, 1e9};
    int same = whole.rc == 0 && whole.n_rows == n_samples, counts[4];
    for (int k = 0; k < 4; k++) {
        result r;
        m = sampled_replay(dt, &n_samples);
        run_in_pieces(m, &s, pieces[k], &r, &counts[k]);
        if (!same_result(&r, &whole)) {
            note("pieces of %g s: rc %d (%s), %d rows", pieces[k], r.rc, r.err, r.n_rows);
            same = 0;
        }
        cst_free(m);
        free(r.rows);
    }
    check(same && counts[0] > 600 && counts[3] == 1,
          "pieces: a sampled replay run in pieces of 0.3, 7.3 and 61 s (%d, %d, %d pieces) and "
          "in one gives one cst_run's %d rows, summary and events bit for bit",
          counts[0], counts[1], counts[2], whole.n_rows);
    free(whole.rows);

    same = 1;
    for (int k = 0; k < 2; k++) {
        result r;
        m = make_scenario(CST_START, 0.0);
        run_in_pieces(m, &SCENARIOS[CST_START], k == 0 ? 1.0 : 40.0, &r, &counts[k]);
        same = same && same_result(&r, &solo[CST_START]);
        cst_free(m);
        free(r.rows);
    }
    check(same && counts[0] >= 2,
          "pieces: cst-start in pieces from every 1 s (%d pieces: at its breakpoints) and 40 s "
          "(%d) gives one cst_run's rows, summary and events bit for bit",
          counts[0], counts[1]);

    /* two breakpoints closer than the breakpoints' rounding: one cst_run lands on the
     * first and skips the second; a piece ending at the second would take a step that
     * run does not: refused */
    m = sampled_replay(dt, &n_samples);
    const double tc[4] = {0.0, 10.0, 10.0 + 5e-12, 200.0}, wc[4] = {100.0, 100.0, 99.0, 99.0};
    set_signal(m, CST_SIG_SLIP_SPEED, 4, tc, wc);
    double *rows = xmalloc((size_t)rows_needed(&s) * NOUT * sizeof(double));
    int n_rows = 0, ended = 0, rc = cst_initialize(m, 0.0);
    if (rc == 0)
        rc = cst_run_begin(m, s.t_end, dt, rows, rows_needed(&s));
    if (rc == 0)
        rc = cst_run_piece(m, 10.0 + 1e-12, &n_rows, &ended);
    char why[300];
    snprintf(why, sizeof why, "%s", cst_last_error(m));
    const int first_ended = ended, after = cst_run_piece(m, 20.0, &n_rows, &ended);
    check(rc == CST_E_PIECE && first_ended && contains(why, "one piece") && after == CST_E_STATE,
          "pieces: a piece that would end at a breakpoint one cst_run skips is CST_E_PIECE "
          "(%d: \"%s\") and ends the run (then %d)",
          rc, why, after);
    free(rows);
    cst_free(m);

    /* a piece without a begun run */
    m = sampled_replay(dt, &n_samples);
    int n = 0, done = 0;
    const int early = cst_initialize(m, 0.0) == 0 ? cst_run_piece(m, 10.0, &n, &done) : 1;
    check(early == CST_E_STATE && done == 0,
          "pieces: cst_run_piece before cst_run_begin is CST_E_STATE (%d)", early);
    cst_free(m);
}

/* A stop request (Ctrl-C) ends a run at its next step with CST_E_STOPPED and
 * holds until cleared; then the model runs on. */
void test_stop_request(void)
{
    enum { N = 12 };
    double rows[N * NOUT];
    int n = 0;
    cst_model *m = make_scenario(GEAR_RAMP, 0.0);
    if (cst_initialize(m, 0.0) != 0)
        die("initialize: %s", cst_last_error(m));
    cst_request_stop();
    int rc = cst_run(m, 1.0, 0.1, rows, N, &n);
    int rc2 = cst_advance(m, 1.0);
    check(rc == CST_E_STOPPED && rc2 == CST_E_STOPPED && cst_stop_requested() &&
              contains(cst_last_error(m), "interrupted"),
          "stop: cst_run and cst_advance after cst_request_stop return CST_E_STOPPED (%d, %d): "
          "\"%s\"", rc, rc2, cst_last_error(m));
    cst_clear_stop();
    rc = cst_run(m, 1.0, 0.1, rows, N, &n);
    check(rc == 0 && !cst_stop_requested() && rows[(size_t)(n - 1) * NOUT + CST_OUT_TIME] == 1.0,
          "stop: after cst_clear_stop the run goes on to its end (rc %d)", rc);
    cst_free(m);
}

/* one invalid value: cst_validate names it and cst_initialize refuses */
void test_invalid_param(const char *name, double value, const char *key, const char *what)
{
    char buf[1024];
    cst_model *m = make_scenario(CST_START, 0.0);
    set(m, name, value);
    const int n = cst_validate(m, 0, buf, (int)sizeof buf);
    char line_start[128];
    snprintf(line_start, sizeof line_start, "%s\t", key);
    check(n == 1 && strncmp(buf, line_start, strlen(line_start)) == 0 && count_lines(buf) == 1,
          "validate: %s: cst_validate reports one problem on the line of %s (%d: \"%.*s\")", what,
          key, n, (int)strcspn(buf, "\n"), buf);
    const int rc = cst_initialize(m, 0.0);
    check(rc == CST_E_PARAM && contains(cst_last_error(m), key),
          "validate: %s: cst_initialize fails with CST_E_PARAM naming %s: \"%s\"", what, key,
          cst_last_error(m));
    double rows[4 * NOUT];
    int nr;
    check(cst_run(m, 1.0, 0.5, rows, 4, &nr) == CST_E_STATE,
          "validate: %s: the model cannot be run after the failed cst_initialize", what);
    cst_free(m);
}

void test_several_faults(void)
{
    char buf[2048];
    cst_model *m = make_scenario(CST_START, 0.0);
    set(m, "gearbox.sun_inertia", -6.0);        /* must be > 0 */
    set(m, "gearbox.carrier_inertia", 0.0);     /* must be > 0 */
    set(m, "gearbox.ring_teeth", NAN);          /* needed but not given */
    set(m, "clutch.friction_surfaces", 2.5);    /* not a whole number */
    set(m, "clutch.inner_radius", 0.45);        /* larger than the outer radius */
    set(m, "actuator.time_constant", INFINITY); /* not finite */
    static const char *const keys[] = {"gearbox.sun_inertia", "gearbox.carrier_inertia",
                                       "gearbox.ring_teeth", "clutch.friction_surfaces",
                                       "clutch.inner_radius", "actuator.time_constant"};
    const int n_keys = (int)(sizeof keys / sizeof keys[0]);
    const int n = cst_validate(m, 0, buf, (int)sizeof buf);
    int each_once = 1;
    for (int i = 0; i < n_keys; i++) {
        const int found = lines_starting_with(buf, keys[i]);
        if (found != 1) {
            note("%s reported %d times", keys[i], found);
            each_once = 0;
        }
    }
    /* every line is "key<TAB>reason" with a non-empty reason */
    int tabs = 1;
    for (const char *line = buf; *line;) {
        const size_t len = strcspn(line, "\n");
        const char *tab = memchr(line, '\t', len);
        if (!tab || tab + 1 >= line + len || line[len] != '\n')
            tabs = 0;
        line += len + (line[len] == '\n');
    }
    check(n == n_keys && count_lines(buf) == n_keys && each_once && tabs,
          "validate: %d faults give count %d and %d lines \"key<TAB>reason\", one per key", n_keys,
          n, count_lines(buf));
    for (const char *line = buf; *line;) {
        const int len = (int)strcspn(line, "\n");
        note("  %.*s", len, line);
        line += len + (line[len] == '\n');
    }

    /* the count does not depend on the buffer */
    char small[24];
    memset(small, 'x', sizeof small);
    const int n_small = cst_validate(m, 0, small, (int)sizeof small);
    const int n_null = cst_validate(m, 0, NULL, 0);
    check(n_small == n_keys && n_null == n_keys && memchr(small, '\0', sizeof small) != NULL,
          "validate: a short buffer is truncated and terminated, the count stays %d (%d, %d)",
          n_keys, n_small, n_null);
    const int n_values = cst_validate(m, CST_VALIDATE_VALUES_ONLY, buf, (int)sizeof buf);
    check(n_values == n_keys - 1 && !contains(buf, "gearbox.ring_teeth"),
          "validate: CST_VALIDATE_VALUES_ONLY checks the given values only (%d problems)",
          n_values);
    const int rc = cst_initialize(m, 0.0);
    check(rc == CST_E_PARAM && cst_last_error(m)[0] != '\0' && !strchr(cst_last_error(m), '\n'),
          "validate: cst_initialize with several faults fails with a one-line message: \"%s\"",
          cst_last_error(m));

    /* every buffer size, each allocated to its exact size so that a write
     * past the end is caught by AddressSanitizer */
    cst_validate(m, 0, buf, (int)sizeof buf);
    int sizes_ok = 1;
    for (int size = 1; size <= 160; size++) {
        char *b = xmalloc((size_t)size);
        memset(b, 'x', (size_t)size);
        const int k = cst_validate(m, 0, b, size);
        const int terminated = memchr(b, '\0', (size_t)size) != NULL;
        /* the text is a prefix of the full report */
        if (k != n_keys || !terminated || strncmp(b, buf, strlen(b)) != 0) {
            if (sizes_ok)
                note("size %d: count %d, %s: \"%s\"", size, k,
                     terminated ? "terminated" : "not terminated", terminated ? b : "");
            sizes_ok = 0;
        }
        free(b);
    }
    check(sizes_ok, "validate: buffers of 1 to 160 bytes each get a terminated prefix of the "
                    "report and the full count");

    /* an unknown code of an enumeration */
    set(m, "scenario.clutch_control", 7.0);
    const int n_enum = cst_validate(m, 0, buf, (int)sizeof buf);
    check(n_enum >= 1 && contains(buf, "scenario.clutch_control\t"),
          "validate: an enumeration code out of range is reported (%d)", n_enum);
    cst_free(m);

    /* and the configurations used here are valid as set up */
    int all_valid = 1;
    for (int w = 0; w < N_SCENARIOS; w++) {
        cst_model *ok = make_scenario(w, 0.0);
        const int k = cst_validate(ok, 0, buf, (int)sizeof buf);
        if (k != 0) {
            note("%s: %s", SCENARIOS[w].name, buf);
            all_valid = 0;
        }
        cst_free(ok);
    }
    check(all_valid, "validate: the three built-in configurations report no problem");
}

void test_signals(const result *solo)
{
    cst_model *m = make_scenario(THERMAL_STEP, 0.0);
    const double t_ok[3] = {0.0, 1.0, 2.0};
    const double v_ok[3] = {10.0, 20.0, 30.0};
    const double t_nan[3] = {0.0, NAN, 2.0};
    const double v_nan[3] = {10.0, NAN, 30.0};
    const double v_inf[3] = {10.0, INFINITY, 30.0};
    const double t_back[3] = {0.0, 2.0, 1.0};
    const double t_triple[4] = {0.0, 1.0, 1.0, 1.0};
    const double v4[4] = {1.0, 2.0, 3.0, 4.0};
    const int sig = CST_SIG_CLUTCH_TORQUE;
    int rc = cst_set_signal(m, sig, 3, t_ok, v_nan, CST_INTERP_LINEAR);
    check(rc == CST_E_PARAM && contains(cst_last_error(m), "clutch_torque"),
          "signal: a NaN value is refused with CST_E_PARAM: \"%s\"", cst_last_error(m));
    rc = cst_set_signal(m, sig, 3, t_nan, v_ok, CST_INTERP_LINEAR);
    check(rc == CST_E_PARAM, "signal: a NaN time is refused with CST_E_PARAM: \"%s\"",
          cst_last_error(m));
    rc = cst_set_signal(m, sig, 3, t_ok, v_inf, CST_INTERP_LINEAR);
    check(rc == CST_E_PARAM, "signal: an infinite value is refused with CST_E_PARAM");
    rc = cst_set_signal(m, sig, 3, t_back, v_ok, CST_INTERP_LINEAR);
    check(rc == CST_E_PARAM && contains(cst_last_error(m), "backwards"),
          "signal: time going backwards is refused with CST_E_PARAM: \"%s\"", cst_last_error(m));
    rc = cst_set_signal(m, sig, 4, t_triple, v4, CST_INTERP_LINEAR);
    check(rc == CST_E_PARAM, "signal: a time given three times is refused: \"%s\"",
          cst_last_error(m));
    rc = cst_set_signal(m, sig, 3, t_ok, v_ok, 5);
    check(rc == CST_E_PARAM, "signal: an unknown interpolation is refused");
    rc = cst_set_signal(m, sig, -1, t_ok, v_ok, CST_INTERP_LINEAR);
    check(rc == CST_E_PARAM, "signal: a negative length is refused");
    /* a refused table leaves the previous one in place (cstsim.h) */
    result r;
    run_model(m, &SCENARIOS[THERMAL_STEP], &r);
    check(r.rc == 0 && same_result(&r, solo),
          "signal: after refused tables the previous clutch_torque table is kept intact");
    free(r.rows);
    /* a jump (a time given twice) is allowed */
    const double t_jump[4] = {0.0, 1.0, 1.0, 2.0};
    rc = cst_set_signal(m, sig, 4, t_jump, v4, CST_INTERP_LINEAR);
    check(rc == 0, "signal: a jump (time given twice) is accepted");

    /* HTC table axes */
    const double f_bad[2] = {1.0, 1.0}, s_ok[2] = {0.0, 1.0}, hv[4] = {1, 2, 3, 4};
    const double hv_neg[4] = {1, -2, 3, 4};
    rc = cst_set_htc_table(m, 2, f_bad, 2, s_ok, hv);
    check(rc == CST_E_PARAM, "htc: a table axis that does not increase is refused: \"%s\"",
          cst_last_error(m));
    rc = cst_set_htc_table(m, 2, s_ok, 2, s_ok, hv_neg);
    check(rc == CST_E_PARAM, "htc: a negative table value is refused: \"%s\"",
          cst_last_error(m));
    cst_free(m);
}

void test_nonfinite(void)
{
    /* a clutch torque of 1e306 N*m used to run until the state overflowed; it is
     * refused where it is set now, and the model keeps the torque it had */
    const scenario *s = &SCENARIOS[THERMAL_STEP];
    cst_model *m = make_scenario(THERMAL_STEP, 0.0);
    const double t0[1] = {0.0}, huge[1] = {1e306}, big[1] = {1e12};
    int rc = cst_set_signal(m, CST_SIG_CLUTCH_TORQUE, 1, t0, huge, CST_INTERP_LINEAR);
    check(rc == CST_E_PARAM && contains(cst_last_error(m), "plausibility") &&
              contains(cst_last_error(m), "clutch_torque"),
          "nonfinite: a 1e306 N*m clutch torque is refused as beyond plausibility: \"%s\"",
          cst_last_error(m));
    rc = cst_set_input(m, CST_SIG_AMBIENT_TEMPERATURE, -1e300, 0);
    check(rc == CST_E_PARAM && contains(cst_last_error(m), "plausibility"),
          "nonfinite: an input of -1e300 is refused as beyond plausibility: \"%s\"",
          cst_last_error(m));
    result r;
    run_model(m, s, &r);
    /* 130 N*m at 25 rpm for 120 s, then at 10 rpm for 120 s; 1e-3: the run's
     * tolerance is 1e-6, the margin is for the slip step's rounding */
    const double heat = 130.0 * (25.0 + 10.0) * RPM * 120.0;
    check(r.rc == 0 && fabs(r.summary.clutch_heat - heat) < 1e-3 * heat,
          "nonfinite: after the refusals the run has its 130 N*m (rc %d, heat %g J)", r.rc,
          r.summary.clutch_heat);
    free(r.rows);
    /* the largest plausible torque runs to the end with finite numbers, or stops
     * with an error that names the time: never a non-finite row */
    set_signal(m, CST_SIG_CLUTCH_TORQUE, 1, t0, big);
    run_model(m, s, &r);
    int finite = 1;
    for (int i = 0; i < r.n_rows * NOUT; i++)
        finite &= isfinite(r.rows[i]) != 0;
    check(finite && (r.rc == 0 || contains(r.err, "t = ")),
          "nonfinite: a 1e12 N*m torque gives finite rows (%d rows, rc %d: \"%s\")", r.n_rows,
          r.rc, r.err);
    free(r.rows);
    cst_free(m);
}

/* The induction motor's curve as points (cst_set_motor_curve): refusals that name the
 * point, a refused curve keeps the one before, and clones and saved states carry it. */
void test_motor_curve(void)
{
    cst_model *m = cst_create();
    const double s[4] = {0.0, 0.01, 0.1, 1.0}, T[4] = {0.0, 5000.0, 12000.0, 8000.0};
    const double I[4] = {200.0, 800.0, 4000.0, 5000.0};
    const double s_back[4] = {0.0, 0.1, 0.01, 1.0}, T_dip[4] = {0.0, 5000.0, 4000.0, 8000.0};
    const double T_zero[4] = {10.0, 5000.0, 12000.0, 8000.0}, I_neg[4] = {200.0, 800.0, -1.0, 5000.0};
    const double s_short[4] = {0.0, 0.01, 0.1, 0.9};
    check(cst_set_motor_curve(m, 4, s, T, I) == 0, "motor curve: a good curve is taken");
    const size_t size = cst_state_size(m);
    const struct {
        const double *s, *T, *I;
        const char *says;
    } bad[] = {
        {s_back, T, NULL, "motor.curve: point 3, slip:"},
        {s, T_dip, NULL, "motor.curve: point 3, torque: must rise"},
        {s, T_zero, NULL, "motor.curve: point 1, torque: must be 0"},
        {s, T, I_neg, "motor.curve: point 3, current:"},
        {s_short, T, NULL, "motor.curve: point 4, slip: the curve must reach standstill"},
        {s + 1, T + 1, I + 1, "motor.curve: point 1, slip: a curve with currents"},
    };
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        const int n = bad[k].s == s + 1 ? 3 : 4;
        const int rc = cst_set_motor_curve(m, n, bad[k].s, bad[k].T, bad[k].I);
        check(rc == CST_E_PARAM && strncmp(cst_last_error(m), bad[k].says, strlen(bad[k].says)) == 0,
              "motor curve: refused naming the point: \"%s\"", cst_last_error(m));
    }
    check(cst_state_size(m) == size, "motor curve: a refused curve keeps the one before");
    /* a clone has the curve, and a saved setup restores it into a model without one */
    cst_model *c = cst_clone_setup(m);
    check(c && cst_state_size(c) == size, "motor curve: a clone carries the curve");
    unsigned char *buf = malloc(size);
    cst_model *r = cst_create();
    check(buf && cst_state_save(m, buf, size) == 0 && cst_state_restore(r, buf, size) == 0 &&
              cst_state_size(r) == size,
          "motor curve: a saved state carries the curve (%zu bytes)", size);
    /* motor.curve = table without a curve is named by validation */
    static char why[1 << 16];
    cst_set_motor_curve(r, 0, NULL, NULL, NULL);
    cst_set_param(r, cst_param_index("motor.model"), CST_MOTOR_INDUCTION);
    cst_set_param(r, cst_param_index("motor.curve"), CST_MOTOR_CURVE_TABLE);
    check(cst_validate(r, 0, why, (int)sizeof why) > 0 && contains(why, "motor.curve\tis a table"),
          "motor curve: motor.curve = table without a curve is a problem of motor.curve");
    free(buf);
    cst_free(r);
    cst_free(c);
    cst_free(m);
}

/*
 * The FMI 2.0 adapter (core/fmi/fmi2_cstsim.c) driven from C, for the
 * sanitizers: Co-Simulation and Model Exchange sessions, FMU state get, set,
 * serialise and restore, reset, and refused calls, with every allocation
 * checked by AddressSanitizer and LeakSanitizer.
 *
 * It is compiled against the sources/ of an exported FMU (the generated
 * cstsim_fmu_config.h is there) by tests/test_fmu.py; it prints "ok - ..." or
 * "not ok - ..." per check and a final "# N checks, M failed".
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cstsim.h"
#include "cstsim_fmu_config.h"
#include "fmi2Functions.h"

static int n_checks, n_failed, n_logged_errors;

static void check(int ok, const char *what)
{
    n_checks++;
    if (!ok)
        n_failed++;
    printf("%s - %s\n", ok ? "ok" : "not ok", what);
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    (void)category;
    va_list ap;
    va_start(ap, message);
    printf("# [%s %d] ", name, (int)status);
    vprintf(message, ap);
    printf("\n");
    va_end(ap);
    if (status >= fmi2Error)
        n_logged_errors++;
}

static const fmi2CallbackFunctions CALLBACKS = {logger, calloc, free, NULL, NULL};

/* value references of all outputs */
static size_t output_refs(fmi2ValueReference *vr)
{
    size_t n = 0;
    for (size_t i = 0; i < CST_FMU_N_VARS; i++)
        if (CST_FMU_VARS[i].kind == CST_FMU_OUTPUT)
            vr[n++] = CST_FMU_VARS[i].vr;
    return n;
}

static fmi2Component start(fmi2Type type, const char *name)
{
    fmi2Component c = fmi2Instantiate(name, type, CST_FMU_GUID, "", &CALLBACKS, fmi2False,
                                      fmi2False);
    if (!c)
        return NULL;
    if (fmi2SetupExperiment(c, fmi2True, 1e-6, 0.0, fmi2False, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK) {
        fmi2FreeInstance(c);
        return NULL;
    }
    return c;
}

/* Co-simulation from t0 in n steps of h; the outputs after the last step. */
static int steps(fmi2Component c, double t0, int n, double h, double *out)
{
    fmi2ValueReference vr[CST_NUM_OUTPUTS];
    const size_t nv = output_refs(vr);
    for (int k = 0; k < n; k++)
        if (fmi2DoStep(c, t0 + k * h, h, fmi2True) != fmi2OK ||
            fmi2GetReal(c, vr, nv, out) != fmi2OK)
            return -1;
    return 0;
}

/* Initialisation mode: outputs readable there, a bad value refused where it is
 * set, a set-up changed after a read initialised again at the exit. */
static void test_initialisation_mode(void)
{
    fmi2Component c = fmi2Instantiate("init", fmi2CoSimulation, CST_FMU_GUID, "", &CALLBACKS,
                                      fmi2False, fmi2False);
    check(c != NULL, "initialisation mode: instantiate");
    if (!c)
        return;
    check(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK &&
              fmi2EnterInitializationMode(c) == fmi2OK,
          "enter initialisation mode");
    fmi2ValueReference vr[CST_NUM_OUTPUTS];
    double out[CST_NUM_OUTPUTS], again[CST_NUM_OUTPUTS];
    const size_t nv = output_refs(vr);
    check(fmi2GetReal(c, vr, nv, out) == fmi2OK, "outputs are readable in initialisation mode");
    const fmi2ValueReference scale = 2000u + (fmi2ValueReference)CST_P_HTC_SCALE;
    const double bad = NAN, half = 0.5, neg = -1.0;
    const int logged = n_logged_errors;
    check(fmi2SetReal(c, &scale, 1, &bad) == fmi2Error, "a NaN parameter is refused");
    check(fmi2SetReal(c, &scale, 1, &neg) == fmi2Error, "a negative HTC multiplier is refused");
    check(n_logged_errors == logged + 2, "both refusals logged");
    check(fmi2SetReal(c, &scale, 1, &half) == fmi2OK, "a good value is taken");
    check(fmi2GetReal(c, vr, nv, again) == fmi2OK, "read again after the change");
    /* outputs come in id order without time: the HTC's is at CST_OUT_HTC - 1 */
    const int htc = CST_OUT_HTC - 1;
    check(out[htc] > 0.0 && fabs(again[htc] - 0.5 * out[htc]) <= 1e-12 * out[htc],
          "the new HTC multiplier reached the model: the initial HTC halved");
    check(fmi2ExitInitializationMode(c) == fmi2OK, "exit initialisation mode");
    check(steps(c, 0.0, 4, 0.5, out) == 0, "steps after initialisation mode");
    fmi2FreeInstance(c);
}

static void test_co_simulation(void)
{
    /* the outputs without time fill all but the last element, which stays zero */
    double a[CST_NUM_OUTPUTS] = {0}, b[CST_NUM_OUTPUTS] = {0}, c2[CST_NUM_OUTPUTS] = {0};
    fmi2Component c = start(fmi2CoSimulation, "cs");
    check(c != NULL, "co-simulation: instantiate and initialise");
    if (!c)
        return;
    check(steps(c, 0.0, 40, 0.5, a) == 0, "co-simulation: 40 steps of 0.5 s");
    fmi2FMUstate s = NULL;
    check(fmi2GetFMUstate(c, &s) == fmi2OK && s, "get FMU state at 20 s");
    const fmi2FMUstate first = s;
    check(fmi2GetFMUstate(c, &s) == fmi2OK && s == first,
          "get FMU state again into the same memory");
    size_t size = 0;
    check(fmi2SerializedFMUstateSize(c, s, &size) == fmi2OK && size > 0, "serialised size");
    fmi2Byte *bytes = malloc(size);
    check(bytes && fmi2SerializeFMUstate(c, s, bytes, size) == fmi2OK, "serialise");
    check(fmi2SerializeFMUstate(c, s, bytes, size - 1) == fmi2Error,
          "serialise into a short buffer is refused");
    check(steps(c, 20.0, 60, 0.5, a) == 0, "continue to 50 s");
    check(fmi2SetFMUstate(c, s) == fmi2OK, "set FMU state");
    check(steps(c, 20.0, 60, 0.5, b) == 0 && memcmp(a, b, sizeof a) == 0,
          "continuation after set state is bit-identical");
    fmi2FMUstate back = NULL;
    check(fmi2DeSerializeFMUstate(c, bytes, size, &back) == fmi2OK, "deserialise");
    check(fmi2DeSerializeFMUstate(c, bytes, size - 3, &back) == fmi2Error,
          "deserialise of truncated bytes is refused");
    fmi2Component other = start(fmi2CoSimulation, "other");
    check(other && fmi2SetFMUstate(other, back) == fmi2OK, "a second instance takes the state");
    check(other && steps(other, 20.0, 60, 0.5, c2) == 0 && memcmp(a, c2, sizeof a) == 0,
          "and continues bit-identically");
    fmi2FreeFMUstate(c, &s);
    fmi2FreeFMUstate(c, &back);
    check(s == NULL && back == NULL, "free FMU state clears the pointer");
    free(bytes);

    /* refused calls: an error status, a logged message, and the instance goes on */
    const int logged = n_logged_errors;
    fmi2ValueReference bad = 999999u;
    double v = 0.0;
    check(fmi2GetReal(c, &bad, 1, &v) == fmi2Error, "unknown value reference is refused");
    check(fmi2DoStep(c, 1.0, 0.5, fmi2True) == fmi2Error, "a step from the wrong time is refused");
    check(fmi2DoStep(c, 50.0, -1.0, fmi2True) == fmi2Error, "a negative step is refused");
    check(fmi2EnterInitializationMode(c) == fmi2Error, "initialisation mode after it");
    check(n_logged_errors == logged + 4, "every refusal logged a message");
    check(steps(c, 50.0, 2, 0.5, a) == 0, "the instance steps on after the refusals");

    check(fmi2Reset(c) == fmi2OK, "reset");
    check(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK &&
              fmi2EnterInitializationMode(c) == fmi2OK && fmi2ExitInitializationMode(c) == fmi2OK,
          "initialise again after reset");
    check(steps(c, 0.0, 2, 0.5, a) == 0, "steps after reset");
    check(fmi2Terminate(c) == fmi2OK, "terminate");
    fmi2FreeInstance(c);
    if (other)
        fmi2FreeInstance(other);
}

static void test_model_exchange(void)
{
    fmi2Component c = start(fmi2ModelExchange, "me");
    check(c != NULL, "model exchange: instantiate and initialise");
    if (!c)
        return;
    fmi2EventInfo info;
    check(fmi2NewDiscreteStates(c, &info) == fmi2OK, "initial event iteration");
    check(fmi2EnterContinuousTimeMode(c) == fmi2OK, "continuous-time mode");
    double x[CST_FMU_N_STATES], dx[CST_FMU_N_STATES], nominal[CST_FMU_N_STATES];
    const int nz = cst_event_indicator_count();
    double *z = calloc((size_t)nz, sizeof(double));
    double *z_prev = calloc((size_t)nz, sizeof(double));
    check(fmi2GetNominalsOfContinuousStates(c, nominal, CST_FMU_N_STATES) == fmi2OK,
          "nominals of the states");
    check(fmi2GetEventIndicators(c, z_prev, (size_t)nz) == fmi2OK, "event indicators");
    check(fmi2GetContinuousStates(c, x, CST_FMU_N_STATES + 1) == fmi2Error,
          "a wrong number of states is refused");
    /* explicit Euler with 1 ms steps over 10 s, handling state and time events */
    int ok = 1, n_events = 0;
    double t = 0.0;
    const double h = 1e-3;
    for (int k = 0; k < 10000 && ok; k++) {
        ok &= fmi2GetContinuousStates(c, x, CST_FMU_N_STATES) == fmi2OK;
        ok &= fmi2GetDerivatives(c, dx, CST_FMU_N_STATES) == fmi2OK;
        t += h;
        for (int i = 0; i < CST_FMU_N_STATES; i++)
            x[i] += h * dx[i];
        ok &= fmi2SetTime(c, t) == fmi2OK;
        ok &= fmi2SetContinuousStates(c, x, CST_FMU_N_STATES) == fmi2OK;
        fmi2Boolean enter = fmi2False, stop = fmi2False;
        ok &= fmi2CompletedIntegratorStep(c, fmi2True, &enter, &stop) == fmi2OK;
        ok &= fmi2GetEventIndicators(c, z, (size_t)nz) == fmi2OK;
        int crossed = info.nextEventTimeDefined && t >= info.nextEventTime;
        for (int i = 0; i < nz; i++)
            crossed |= (z[i] < 0.0) != (z_prev[i] < 0.0);
        if (crossed) {
            n_events++;
            ok &= fmi2EnterEventMode(c) == fmi2OK;
            ok &= fmi2NewDiscreteStates(c, &info) == fmi2OK;
            ok &= fmi2EnterContinuousTimeMode(c) == fmi2OK;
            ok &= fmi2GetEventIndicators(c, z, (size_t)nz) == fmi2OK;
        }
        memcpy(z_prev, z, (size_t)nz * sizeof(double));
    }
    check(ok, "10 s of explicit Euler with event handling");
    check(fmi2SetTime(c, NAN) == fmi2Error, "a NaN time is refused");
    check(fmi2SetTime(c, t) == fmi2OK, "and the instance goes on");
    /* within 10 s of cst-start: the fill at 1 s, the engagement near 5.3 s and the
     * belt's breakaway near 8.5 s, besides the HTC lag's switches */
    check(n_events >= 3, "events were handled (fill, engagement, breakaway, ...)");
    /* an output's value reference is its id */
    const fmi2ValueReference temp = (fmi2ValueReference)CST_OUT_DISC_TEMPERATURE;
    double T = NAN;
    check(fmi2GetReal(c, &temp, 1, &T) == fmi2OK && T > 40.0 && T < 200.0,
          "the disc temperature is readable and has risen above the oil's 40 degC");
    fmi2FMUstate s = NULL;
    check(fmi2GetFMUstate(c, &s) == fmi2OK, "get the ME state");
    check(fmi2SetFMUstate(c, s) == fmi2OK, "set the ME state");
    fmi2Component cs = start(fmi2CoSimulation, "cs2");
    check(cs && fmi2SetFMUstate(cs, s) == fmi2Error,
          "an ME state is refused by a co-simulation instance");
    fmi2FreeFMUstate(c, &s);
    if (cs)
        fmi2FreeInstance(cs);
    free(z);
    free(z_prev);
    fmi2Terminate(c);
    fmi2FreeInstance(c);
}

int main(void)
{
    check(fmi2Instantiate("x", fmi2CoSimulation, "{not-this-fmu}", "", &CALLBACKS, fmi2False,
                          fmi2False) == NULL,
          "a wrong GUID is refused");
    test_initialisation_mode();
    test_co_simulation();
    test_model_exchange();
    printf("# %d checks, %d failed\n", n_checks, n_failed);
    return n_failed != 0;
}

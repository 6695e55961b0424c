/*
 * FMI 2.0 adapter: Co-Simulation and Model Exchange on top of the cstsim C API.
 *
 * The variables, their value references and start values come from
 * cstsim_fmu_config.h, which the exporter (cstsim fmu export) writes in the same
 * pass as modelDescription.xml, from the core's own parameter, signal and output
 * tables.  Nothing here is a second model: every call goes to cstsim.h.
 *
 * Value references: outputs 1.. (the output id), inputs 1000 + signal id,
 * parameters 2000 + parameter id, states 3000 + i, derivatives 4000 + i.
 *
 * This file: instances, their set-up and initialisation, and the helpers the
 * adapter's other files share (fmi2_cstsim.h lists them).
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_cstsim.h"

/* ---- messages and checks shared by the adapter's files ------------------------- */

void fmu_log(component *c, fmi2Status status, const char *category, const char *fmt, ...)
{
    if (!c || !c->cb.logger)
        return;
    if (status == fmi2OK && !c->logging)
        return;
    char msg[600];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, "%s", msg);
}

fmi2Status fmu_fail(component *c, const char *fmt, const char *detail)
{
    fmu_log(c, fmi2Error, "logStatusError", fmt, detail);
    return fmi2Error;
}

fmi2Status fmu_core_error(component *c, const char *what)
{
    fmu_log(c, fmi2Error, "logStatusError", "%s: %s", what, cst_last_error(c->m));
    c->phase = PH_ERROR;
    return fmi2Error;
}

static const char *const PHASE_NAMES[] = {
    "after fmi2Instantiate", "in initialisation mode", "while stepping", "in event mode",
    "in continuous-time mode", "after fmi2Terminate", "after an error"};

int fmu_allowed(component *c, const char *fn, unsigned phases)
{
    if (!c || c->magic != FMU_MAGIC) /* NULL, or an instance already freed */
        return 0;
    if (c->phase < PH_INSTANTIATED || c->phase > PH_ERROR) { /* never: a phase is checked */
        fmu_log(c, fmi2Error, "logStatusError", "%s: the instance is in no known phase", fn);
        return 0;
    }
    if (phases & (1u << c->phase))
        return 1;
    fmu_log(c, fmi2Error, "logStatusError", "%s may not be called %s", fn,
            PHASE_NAMES[c->phase]);
    return 0;
}

static int by_vr(const void *key, const void *var)
{
    const unsigned a = *(const unsigned *)key, b = ((const cst_fmu_var *)var)->vr;
    return (a > b) - (a < b);
}

/* CST_FMU_VARS is written sorted by value reference */
static const cst_fmu_var *lookup(fmi2ValueReference vr)
{
    const unsigned key = (unsigned)vr;
    return bsearch(&key, CST_FMU_VARS, CST_FMU_N_VARS, sizeof CST_FMU_VARS[0], by_vr);
}

const cst_fmu_var *fmu_variable(component *c, const char *fn, fmi2ValueReference vr,
                                int integer)
{
    const cst_fmu_var *v = lookup(vr);
    if (!v) {
        fmu_log(c, fmi2Error, "logStatusError", "%s: no variable has value reference %u", fn,
                (unsigned)vr);
        return NULL;
    }
    if (v->is_integer != integer) {
        fmu_log(c, fmi2Error, "logStatusError", "%s: %s (value reference %u) is %s", fn,
                v->name, (unsigned)vr, v->is_integer ? "an Integer" : "a Real");
        return NULL;
    }
    return v;
}

fmi2Status fmu_finite_values(component *c, const char *fn, const char *what, const double *v,
                             size_t n)
{
    for (size_t i = 0; i < n; i++) {
        if (isfinite(v[i]))
            continue;
        char which[40] = "";
        if (n > 1)
            snprintf(which, sizeof which, " (number %zu)", i);
        fmu_log(c, fmi2Error, "logStatusError",
                "%s: %s%s is %g at t = %.9g s: the model has left the range where its numbers "
                "mean anything (check the parameters, inputs and states set)",
                fn, what, which, v[i], cst_get_time(c->m));
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmu_check_finite(component *c, const char *fn)
{
    double out[CST_NUM_OUTPUTS];
    if (cst_get_outputs(c->m, out) != 0)
        return fmu_core_error(c, fn);
    for (int i = 0; i < CST_NUM_OUTPUTS; i++) {
        if (isfinite(out[i]))
            continue;
        fmu_log(c, fmi2Error, "logStatusError",
                "%s: the output %s is %g at t = %.9g s: the model has left the range where its "
                "numbers mean anything (check the parameters and inputs set)",
                fn, cst_output_name(i), out[i], cst_get_time(c->m));
        c->phase = PH_ERROR;
        return fmi2Error;
    }
    return fmi2OK;
}

/* ---- set-up ------------------------------------------------------------------ */

static int setup(component *c)
{
    cst_model *m = cst_create();
    if (!m || cst_set_step_budget(m, CST_FMU_STEP_BUDGET) != 0) {
        cst_free(m);
        return -1;
    }
    for (int i = 0; i < CST_NUM_PARAMS; i++)
        cst_set_param(m, i, CST_FMU_PARAM_START[i]);
    if (CST_FMU_HTC_NF > 0 &&
        cst_set_htc_table(m, CST_FMU_HTC_NF, CST_FMU_HTC_FORCE, CST_FMU_HTC_NN,
                          CST_FMU_HTC_SPEED, CST_FMU_HTC_VALUES) != 0) {
        cst_free(m);
        return -1;
    }
    if (CST_FMU_MOTOR_CURVE_N > 0 &&
        cst_set_motor_curve(m, CST_FMU_MOTOR_CURVE_N, CST_FMU_MOTOR_CURVE_SLIP,
                            CST_FMU_MOTOR_CURVE_TORQUE,
                            CST_FMU_MOTOR_CURVE_HAS_CURRENT ? CST_FMU_MOTOR_CURVE_CURRENT
                                                            : NULL) != 0) {
        cst_free(m);
        return -1;
    }
    for (int k = 0; k < CST_FMU_N_INPUTS; k++) {
        c->inputs[k] = CST_FMU_INPUT_START[k];
        c->input_set[k] = 0;
        cst_set_input(m, CST_FMU_INPUT_IDS[k], c->inputs[k], 0);
    }
    cst_free(c->m);
    c->m = m;
    c->dirty = 1;
    c->warned_edge = 0;
    return 0;
}

/* Initialise the model from the current set-up (initialisation mode).  An input
 * the importer has not set follows the parameter it defaults to, as in cstsim
 * run.  A failure is reported without ending the instance: the importer may
 * correct the set-up and try again. */
fmi2Status fmu_prepare_run(component *c)
{
    if (!c->dirty && cst_state_count(c->m) > 0)
        return fmi2OK;
    for (int k = 0; k < CST_FMU_N_INPUTS; k++) {
        if (c->input_set[k] || CST_FMU_INPUT_PARAM[k] < 0)
            continue;
        const double v = cst_get_param(c->m, CST_FMU_INPUT_PARAM[k]);
        if (cst_set_input(c->m, CST_FMU_INPUT_IDS[k], v, 0) == 0)
            c->inputs[k] = v;
    }
    if (cst_set_solver(c->m, c->rtol, 0.0, 0.0) != 0 ||
        cst_initialize(c->m, c->start_time) != 0) {
        fmu_log(c, fmi2Error, "logStatusError", "initialisation failed: %s",
                cst_last_error(c->m));
        return fmi2Error;
    }
    c->dirty = 0;
    return fmi2OK;
}

/* Warn once when the HTC table has been read at its grid's edge while the clutch
 * slips (the core notes the time; the HTC is held at the edge values there). */
void fmu_check_table_edge(component *c)
{
    if (c->warned_edge || isnan(cst_htc_edge_time(c->m)))
        return;
    c->warned_edge = 1;
    fmu_log(c, fmi2Warning, "logStatusWarning",
            "from t = %.6g s the HTC table is read at or beyond the edge of its grid (%.4g N, "
            "%.4g rad/s) while the clutch slips: the HTC is held at its edge values there, and "
            "the disc temperature rests on them",
            cst_htc_edge_time(c->m), CST_FMU_HTC_FORCE[CST_FMU_HTC_NF > 0 ? CST_FMU_HTC_NF - 1 : 0],
            CST_FMU_HTC_SPEED[CST_FMU_HTC_NN > 0 ? CST_FMU_HTC_NN - 1 : 0]);
}

/* A failed fmi2Instantiate: say why, free what was allocated. */
static fmi2Component not_instantiated(component *c, const char *why, const char *detail)
{
    fmu_log(c, fmi2Error, "logStatusError", why, detail);
    free(c->name);
    free(c);
    return NULL;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation;
    (void)visible;
    component *c = calloc(1, sizeof *c);
    if (!c)
        return NULL;
    if (functions)
        c->cb = *functions;
    c->name = malloc(strlen(instanceName ? instanceName : "cstsim") + 1);
    if (!c->name) {
        free(c);
        return NULL;
    }
    strcpy(c->name, instanceName ? instanceName : "cstsim");
    c->logging = loggingOn;
    c->type = fmuType;
    c->rtol = CST_FMU_RTOL;
    if (!fmuGUID || strcmp(fmuGUID, CST_FMU_GUID) != 0)
        return not_instantiated(c, "GUID %s does not match this FMU (" CST_FMU_GUID ")",
                                fmuGUID ? fmuGUID : "(null)");
    if ((fmuType == fmi2ModelExchange && !CST_FMU_HAS_ME) ||
        (fmuType == fmi2CoSimulation && !CST_FMU_HAS_CS))
        return not_instantiated(c, "this FMU was exported without %s",
                                fmuType == fmi2ModelExchange ? "Model Exchange"
                                                             : "Co-Simulation");
    if (setup(c) != 0)
        return not_instantiated(c, "%s", "could not set up the model");
    c->phase = PH_INSTANTIATED;
    c->magic = FMU_MAGIC;
    return c;
}

void fmi2FreeInstance(fmi2Component comp)
{
    component *c = comp;
    if (!c || c->magic != FMU_MAGIC) /* NULL, or freed already */
        return;
    c->magic = 0;
    cst_free(c->m);
    free(c->name);
    free(c);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t n,
                               const fmi2String categories[])
{
    (void)n;
    (void)categories;
    component *c = comp;
    if (!c || c->magic != FMU_MAGIC)
        return fmi2Error;
    c->logging = loggingOn;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)stopTimeDefined; /* the model runs as far as it is stepped */
    (void)stopTime;
    component *c = comp;
    if (!fmu_allowed(c, "fmi2SetupExperiment", P_(PH_INSTANTIATED)))
        return fmi2Error;
    if (toleranceDefined && c->type == fmi2CoSimulation) {
        if (!(tolerance > 0.0 && tolerance < 1.0)) {
            fmu_log(c, fmi2Error, "logStatusError",
                    "fmi2SetupExperiment: the tolerance must be in (0, 1), not %g", tolerance);
            return fmi2Error;
        }
        c->rtol = tolerance;
    }
    if (!isfinite(startTime) || fabs(startTime) > CST_TIME_LIMIT) {
        fmu_log(c, fmi2Error, "logStatusError",
                "fmi2SetupExperiment: the start time must be finite and within +-%g s, not %g",
                CST_TIME_LIMIT, startTime);
        return fmi2Error;
    }
    c->start_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    component *c = comp;
    if (!fmu_allowed(c, "fmi2EnterInitializationMode", P_(PH_INSTANTIATED)))
        return fmi2Error;
    c->phase = PH_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    component *c = comp;
    if (!fmu_allowed(c, "fmi2ExitInitializationMode", P_(PH_INITIALIZATION)))
        return fmi2Error;
    if (fmu_prepare_run(c) != fmi2OK)
        return fmi2Error;
    if (c->type == fmi2ModelExchange) {
        if (cst_state_count(c->m) != CST_FMU_N_STATES) {
            fmu_log(c, fmi2Error, "logStatusError",
                    "the model has %d states, the FMU declares %d: thermal.htc_rise_time and "
                    "htc_fall_time = 0 (no lag) or actuator.time_constant = 0 (an ideal valve) "
                    "remove a state, which Model Exchange cannot follow; export again with "
                    "--set to get that layout", cst_state_count(c->m), CST_FMU_N_STATES);
            return fmi2Error;
        }
        c->phase = PH_EVENT;
    } else {
        c->phase = PH_STEP;
    }
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp)
{
    component *c = comp;
    if (!fmu_allowed(c, "fmi2Terminate", P_(PH_STEP) | P_(PH_EVENT) | P_(PH_CONTINUOUS) | P_(PH_ERROR)))
        return fmi2Error;
    c->phase = PH_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp)
{
    component *c = comp;
    if (!c || c->magic != FMU_MAGIC)
        return fmi2Error;
    if (setup(c) != 0)
        return fmu_fail(c, "%s", "could not set up the model again");
    c->rtol = CST_FMU_RTOL;
    c->phase = PH_INSTANTIATED;
    return fmi2OK;
}

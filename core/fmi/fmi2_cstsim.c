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
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cstsim.h"
#include "cstsim_fmu_config.h"
#include "fmi2Functions.h"

enum phase {
    PH_INSTANTIATED,
    PH_INITIALIZATION,
    PH_STEP,       /* co-simulation, after initialisation */
    PH_EVENT,      /* model exchange */
    PH_CONTINUOUS, /* model exchange */
    PH_TERMINATED,
    PH_ERROR
};

typedef struct component {
    cst_model *m;
    fmi2Type type;
    enum phase phase;
    char *name;
    fmi2CallbackFunctions cb;
    int logging;
    double start_time, rtol;
    double inputs[CST_FMU_N_INPUTS > 0 ? CST_FMU_N_INPUTS : 1];
    int input_set[CST_FMU_N_INPUTS > 0 ? CST_FMU_N_INPUTS : 1]; /* by the importer */
    int dirty;       /* set-up changed since the model was last initialised */
    int warned_edge; /* the HTC table's edge warning was given */
} component;

static void fmu_log(component *c, fmi2Status status, const char *category, const char *fmt, ...)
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

static fmi2Status fail(component *c, const char *fmt, const char *detail)
{
    fmu_log(c, fmi2Error, "logStatusError", fmt, detail);
    return fmi2Error;
}

static fmi2Status core_error(component *c, const char *what)
{
    fmu_log(c, fmi2Error, "logStatusError", "%s: %s", what, cst_last_error(c->m));
    c->phase = PH_ERROR;
    return fmi2Error;
}

static const char *const PHASE_NAMES[] = {
    "after fmi2Instantiate", "in initialisation mode", "while stepping", "in event mode",
    "in continuous-time mode", "after fmi2Terminate", "after an error"};

static int allowed(component *c, const char *fn, unsigned phases)
{
    if (!c)
        return 0;
    if (phases & (1u << c->phase))
        return 1;
    fmu_log(c, fmi2Error, "logStatusError", "%s may not be called %s", fn,
            PHASE_NAMES[c->phase]);
    return 0;
}

static const cst_fmu_var *lookup(fmi2ValueReference vr);

/* The variable of value reference vr, if it has the type asked for; logs why not. */
static const cst_fmu_var *variable(component *c, const char *fn, fmi2ValueReference vr,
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

#define ANY_PHASE 0x7fu
#define P_(x) (1u << (x))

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

/* ---- set-up ------------------------------------------------------------------ */

static int setup(component *c)
{
    cst_model *m = cst_create();
    if (!m)
        return -1;
    for (int i = 0; i < CST_NUM_PARAMS; i++)
        cst_set_param(m, i, CST_FMU_PARAM_START[i]);
    if (CST_FMU_HTC_NF > 0 &&
        cst_set_htc_table(m, CST_FMU_HTC_NF, CST_FMU_HTC_FORCE, CST_FMU_HTC_NN,
                          CST_FMU_HTC_SPEED, CST_FMU_HTC_VALUES) != 0) {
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
static fmi2Status prepare_run(component *c)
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
static void check_table_edge(component *c)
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
    return c;
}

void fmi2FreeInstance(fmi2Component comp)
{
    component *c = comp;
    if (!c)
        return;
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
    if (!c)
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
    if (!allowed(c, "fmi2SetupExperiment", P_(PH_INSTANTIATED)))
        return fmi2Error;
    if (toleranceDefined && c->type == fmi2CoSimulation) {
        if (!(tolerance > 0.0 && tolerance < 1.0)) {
            fmu_log(c, fmi2Error, "logStatusError",
                    "fmi2SetupExperiment: the tolerance must be in (0, 1), not %g", tolerance);
            return fmi2Error;
        }
        c->rtol = tolerance;
    }
    c->start_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    component *c = comp;
    if (!allowed(c, "fmi2EnterInitializationMode", P_(PH_INSTANTIATED)))
        return fmi2Error;
    c->phase = PH_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    component *c = comp;
    if (!allowed(c, "fmi2ExitInitializationMode", P_(PH_INITIALIZATION)))
        return fmi2Error;
    if (prepare_run(c) != fmi2OK)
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
    if (!allowed(c, "fmi2Terminate", P_(PH_STEP) | P_(PH_EVENT) | P_(PH_CONTINUOUS) | P_(PH_ERROR)))
        return fmi2Error;
    c->phase = PH_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp)
{
    component *c = comp;
    if (!c)
        return fmi2Error;
    if (setup(c) != 0)
        return fail(c, "%s", "could not set up the model again");
    c->rtol = CST_FMU_RTOL;
    c->phase = PH_INSTANTIATED;
    return fmi2OK;
}

/* ---- getting and setting ------------------------------------------------------ */

/* What one fmi2GetReal call reads, each part computed at most once, and only if
 * a value reference asks for it. */
typedef struct readings {
    int have_out, have_x, have_dx;
    double out[CST_NUM_OUTPUTS];
    double x[CST_FMU_N_STATES > 0 ? CST_FMU_N_STATES : 1];
    double dx[CST_FMU_N_STATES > 0 ? CST_FMU_N_STATES : 1];
} readings;

static fmi2Status get_one(component *c, const cst_fmu_var *v, double *value, readings *r)
{
    switch (v->kind) {
    case CST_FMU_OUTPUT:
        if (!r->have_out && cst_get_outputs(c->m, r->out) != 0)
            return fmi2Error;
        r->have_out = 1;
        *value = r->out[v->id];
        return fmi2OK;
    case CST_FMU_INPUT:
        *value = c->inputs[v->index];
        return fmi2OK;
    case CST_FMU_PARAM:
        *value = cst_get_param(c->m, v->id);
        return fmi2OK;
    case CST_FMU_STATE:
    case CST_FMU_DERIVATIVE: {
        /* a Co-Simulation instance whose set-up removed a state has fewer */
        if (v->id >= cst_state_count(c->m))
            return fmi2Error;
        const int state = v->kind == CST_FMU_STATE;
        int *have = state ? &r->have_x : &r->have_dx;
        double *buf = state ? r->x : r->dx;
        if (!*have && (state ? cst_get_state(c->m, buf) : cst_get_derivatives(c->m, buf)) != 0)
            return fmi2Error;
        *have = 1;
        *value = buf[v->id];
        return fmi2OK;
    }
    default:
        return fmi2Error;
    }
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    component *c = comp;
    if (!allowed(c, "fmi2GetReal", ANY_PHASE))
        return fmi2Error;
    /* initial values asked for: initialise now (again at the exit if the set-up
     * changes in between) */
    if (c->phase == PH_INITIALIZATION && prepare_run(c) != fmi2OK)
        return fmi2Error;
    const int running = c->phase != PH_INSTANTIATED && cst_state_count(c->m) > 0;
    readings r;
    r.have_out = r.have_x = r.have_dx = 0;
    for (size_t i = 0; i < nvr; i++) {
        const cst_fmu_var *v = variable(c, "fmi2GetReal", vr[i], 0);
        if (!v)
            return fmi2Error;
        if (!running && (v->kind == CST_FMU_OUTPUT || v->kind == CST_FMU_STATE ||
                         v->kind == CST_FMU_DERIVATIVE)) {
            fmu_log(c, fmi2Error, "logStatusError", "fmi2GetReal: %s is known only from "
                    "fmi2EnterInitializationMode on", v->name);
            return fmi2Error;
        }
        if (get_one(c, v, &value[i], &r) != fmi2OK)
            return fail(c, "fmi2GetReal: %s", cst_last_error(c->m));
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    component *c = comp;
    if (!allowed(c, "fmi2GetInteger", ANY_PHASE))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const cst_fmu_var *v = variable(c, "fmi2GetInteger", vr[i], 1);
        if (!v)
            return fmi2Error;
        value[i] = (fmi2Integer)cst_get_param(c->m, v->id);
    }
    return fmi2OK;
}

/* This FMU has no Boolean or String variables: any value reference is refused. */
static fmi2Status no_variables(component *c, const char *fn, const char *type,
                               const fmi2ValueReference vr[], size_t nvr)
{
    if (nvr == 0)
        return fmi2OK;
    fmu_log(c, fmi2Error, "logStatusError", "%s: no %s variable (value reference %u)", fn, type,
            (unsigned)vr[0]);
    return fmi2Error;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    (void)value;
    return no_variables(comp, "fmi2GetBoolean", "Boolean", vr, nvr);
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2String value[])
{
    (void)value;
    return no_variables(comp, "fmi2GetString", "String", vr, nvr);
}

/* A parameter before the run: its own rule is checked at once, so that a bad
 * value is refused where it is set; the rules between parameters (inner below
 * outer radius, ...) are checked when the model is initialised. */
static fmi2Status set_before_run(component *c, const cst_fmu_var *v, double value)
{
    char msg[512];
    if (!isfinite(value)) {
        fmu_log(c, fmi2Error, "logStatusError", "%s = %g: the value must be finite", v->name,
                value);
        return fmi2Error;
    }
    if (cst_check_value(v->id, value, msg, (int)sizeof msg) > 0) {
        char *tab = strchr(msg, '\t'), *nl = strchr(msg, '\n');
        if (nl)
            *nl = '\0';
        fmu_log(c, fmi2Error, "logStatusError", "%s %s", v->name, tab ? tab + 1 : msg);
        return fmi2Error;
    }
    cst_set_param(c->m, v->id, value);
    c->dirty = 1;
    return fmi2OK;
}

static fmi2Status set_one(component *c, const cst_fmu_var *v, double value)
{
    const int before = c->phase == PH_INSTANTIATED || c->phase == PH_INITIALIZATION;
    switch (v->kind) {
    case CST_FMU_INPUT:
        if (cst_set_input(c->m, v->id, value, c->phase == PH_CONTINUOUS ? CST_INPUT_SMOOTH : 0))
            return fail(c, "%s", cst_last_error(c->m));
        c->inputs[v->index] = value;
        c->input_set[v->index] = 1;
        c->dirty |= before;
        return fmi2OK;
    case CST_FMU_PARAM:
        if (before) {
            if (!v->settable) {
                fmu_log(c, fmi2Error, "logStatusError", "%s is a constant of this FMU (export it "
                        "again to change it)", v->name);
                return fmi2Error;
            }
            return set_before_run(c, v, value);
        }
        if (!v->tunable) {
            fmu_log(c, fmi2Error, "logStatusError", "%s can be set only before initialisation",
                 cst_param_name(v->id));
            return fmi2Error;
        }
        if (cst_tune_param(c->m, v->id, value) != 0) {
            fmu_log(c, fmi2Error, "logStatusError", "%s", cst_last_error(c->m));
            return fmi2Error;
        }
        return fmi2OK;
    default:
        fmu_log(c, fmi2Error, "logStatusError", "%s (value reference %u) is %s and cannot be set",
                v->name, v->vr, v->kind == CST_FMU_OUTPUT ? "an output" : "computed by the model");
        return fmi2Error;
    }
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    component *c = comp;
    if (!allowed(c, "fmi2SetReal",
                 P_(PH_INSTANTIATED) | P_(PH_INITIALIZATION) | P_(PH_STEP) | P_(PH_EVENT) |
                     P_(PH_CONTINUOUS)))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const cst_fmu_var *v = variable(c, "fmi2SetReal", vr[i], 0);
        if (!v)
            return fmi2Error;
        if (c->phase == PH_CONTINUOUS && v->kind != CST_FMU_INPUT) {
            fmu_log(c, fmi2Error, "logStatusError", "fmi2SetReal: in continuous-time mode only "
                    "inputs may be set, not %s", v->name);
            return fmi2Error;
        }
        const fmi2Status s = set_one(c, v, value[i]);
        if (s != fmi2OK)
            return s;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    component *c = comp;
    if (!allowed(c, "fmi2SetInteger", P_(PH_INSTANTIATED) | P_(PH_INITIALIZATION)))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const cst_fmu_var *v = variable(c, "fmi2SetInteger", vr[i], 1);
        if (!v)
            return fmi2Error;
        const fmi2Status s = set_one(c, v, (double)value[i]);
        if (s != fmi2OK)
            return s;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    (void)value;
    return no_variables(comp, "fmi2SetBoolean", "Boolean", vr, nvr);
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2String value[])
{
    (void)value;
    return no_variables(comp, "fmi2SetString", "String", vr, nvr);
}

/* ---- FMU state ---------------------------------------------------------------- */

/* A saved FMU state; serialised as these bytes, so it is read back only by
 * the same FMU (same GUID) on the same platform. */
typedef struct saved {
    char guid[40];
    int type;
    size_t size;
    enum phase phase;
    double inputs[CST_FMU_N_INPUTS > 0 ? CST_FMU_N_INPUTS : 1];
    double rtol, start_time;
    unsigned char data[];
} saved;

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state)
{
    component *c = comp;
    if (!allowed(c, "fmi2GetFMUstate", ANY_PHASE))
        return fmi2Error;
    const size_t n = cst_state_size(c->m);
    saved *s = *state;
    if (!s || s->size < n) {
        free(s);
        s = malloc(sizeof *s + n);
        if (!s)
            return fail(c, "%s", "out of memory");
    }
    memset(s->guid, 0, sizeof s->guid);
    strncpy(s->guid, CST_FMU_GUID, sizeof s->guid - 1);
    s->type = (int)c->type;
    s->size = n;
    s->phase = c->phase;
    memcpy(s->inputs, c->inputs, sizeof s->inputs);
    s->rtol = c->rtol;
    s->start_time = c->start_time;
    if (cst_state_save(c->m, s->data, n) != 0) {
        free(s);
        *state = NULL;
        return fail(c, "%s", "could not save the state");
    }
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state)
{
    component *c = comp;
    const saved *s = state;
    if (!allowed(c, "fmi2SetFMUstate", ANY_PHASE))
        return fmi2Error;
    if (!s)
        return fail(c, "%s", "fmi2SetFMUstate: no state given");
    if (strcmp(s->guid, CST_FMU_GUID) != 0 || s->type != (int)c->type)
        return fail(c, "%s", "fmi2SetFMUstate: the state belongs to another FMU or interface");
    if (cst_state_restore(c->m, s->data, s->size) != 0)
        return core_error(c, "restoring the FMU state");
    memcpy(c->inputs, s->inputs, sizeof c->inputs);
    c->rtol = s->rtol;
    c->start_time = s->start_time;
    c->phase = s->phase;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state)
{
    (void)comp;
    if (state) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size)
{
    (void)comp;
    const saved *s = state;
    if (!s)
        return fmi2Error;
    *size = sizeof *s + s->size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size)
{
    component *c = comp;
    const saved *s = state;
    if (!s || size < sizeof *s + s->size)
        return fail(c, "%s", "fmi2SerializeFMUstate: buffer too small");
    memcpy(bytes, s, sizeof *s + s->size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state)
{
    component *c = comp;
    if (size < sizeof(saved))
        return fail(c, "%s", "fmi2DeSerializeFMUstate: too few bytes");
    saved head;
    memcpy(&head, bytes, sizeof head);
    if (memchr(head.guid, 0, sizeof head.guid) == NULL || strcmp(head.guid, CST_FMU_GUID) != 0)
        return fail(c, "%s", "fmi2DeSerializeFMUstate: the bytes are not a state of this FMU "
                             "(another GUID)");
    if (sizeof head + head.size != size)
        return fail(c, "%s", "fmi2DeSerializeFMUstate: the state has the wrong size");
    saved *s = malloc(size);
    if (!s)
        return fail(c, "%s", "out of memory");
    memcpy(s, bytes, size);
    free(*state);
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vu[],
                                        size_t nu, const fmi2ValueReference vk[], size_t nk,
                                        const fmi2Real dvk[], fmi2Real dvu[])
{
    (void)vu;
    (void)nu;
    (void)vk;
    (void)nk;
    (void)dvk;
    (void)dvu;
    return fail(comp, "%s", "directional derivatives are not provided");
}

/* ---- co-simulation -------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fail(comp, "%s", "input derivatives are not supported (inputs are held per step)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fail(comp, "%s", "output derivatives are not provided");
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    component *c = comp;
    if (!allowed(c, "fmi2DoStep", P_(PH_STEP)))
        return fmi2Error;
    const double t = cst_get_time(c->m);
    if (fabs(currentCommunicationPoint - t) > 1e-9 * (1.0 + fabs(t))) {
        fmu_log(c, fmi2Error, "logStatusError", "fmi2DoStep from %.17g, but the FMU is at %.17g",
             currentCommunicationPoint, t);
        return fmi2Error;
    }
    if (!(communicationStepSize > 0.0))
        return fail(c, "%s", "fmi2DoStep: the step size must be > 0");
    if (cst_advance(c->m, currentCommunicationPoint + communicationStepSize) != 0)
        return core_error(c, "fmi2DoStep");
    check_table_edge(c);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp)
{
    return fail(comp, "%s", "fmi2CancelStep: steps are never asynchronous");
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return fail(comp, "%s", "fmi2GetStatus: steps are never asynchronous");
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value)
{
    component *c = comp;
    if (s == fmi2LastSuccessfulTime && c) {
        *value = cst_get_time(c->m);
        return fmi2OK;
    }
    return fail(comp, "%s", "fmi2GetRealStatus: only fmi2LastSuccessfulTime");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return fail(comp, "%s", "fmi2GetIntegerStatus: not provided");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)s;
    (void)value;
    return fail(comp, "%s", "fmi2GetBooleanStatus: not provided");
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return fail(comp, "%s", "fmi2GetStringStatus: not provided");
}

/* ---- model exchange ----------------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component comp)
{
    component *c = comp;
    if (!allowed(c, "fmi2EnterEventMode", P_(PH_EVENT) | P_(PH_CONTINUOUS)))
        return fmi2Error;
    c->phase = PH_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info)
{
    component *c = comp;
    if (!allowed(c, "fmi2NewDiscreteStates", P_(PH_EVENT)))
        return fmi2Error;
    int changed = 0;
    if (cst_update_discrete(c->m, &changed) != 0)
        return core_error(c, "fmi2NewDiscreteStates");
    const double next = cst_next_time_event(c->m);
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = changed ? fmi2True : fmi2False;
    info->nextEventTimeDefined = isfinite(next) ? fmi2True : fmi2False;
    info->nextEventTime = isfinite(next) ? next : 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp)
{
    component *c = comp;
    if (!allowed(c, "fmi2EnterContinuousTimeMode", P_(PH_EVENT)))
        return fmi2Error;
    c->phase = PH_CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp,
                                       fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    component *c = comp;
    if (!allowed(c, "fmi2CompletedIntegratorStep", P_(PH_CONTINUOUS)))
        return fmi2Error;
    if (cst_completed_step(c->m) != 0)
        return core_error(c, "fmi2CompletedIntegratorStep");
    check_table_edge(c);
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time)
{
    component *c = comp;
    if (!allowed(c, "fmi2SetTime", P_(PH_EVENT) | P_(PH_CONTINUOUS)))
        return fmi2Error;
    if (cst_set_time(c->m, time) != 0) /* a bad argument: the instance goes on */
        return fail(c, "fmi2SetTime: %s", cst_last_error(c->m));
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx)
{
    component *c = comp;
    if (!allowed(c, "fmi2SetContinuousStates", P_(PH_EVENT) | P_(PH_CONTINUOUS)))
        return fmi2Error;
    if ((int)nx != cst_state_count(c->m))
        return fail(c, "%s", "fmi2SetContinuousStates: wrong number of states");
    if (cst_set_state(c->m, x) != 0) /* a bad argument: the instance goes on */
        return fail(c, "fmi2SetContinuousStates: %s", cst_last_error(c->m));
    return fmi2OK;
}

/* The preamble of the Model Exchange getters: the right phase (initialising the
 * model in initialisation mode) and the right number of values. */
enum { STATES, INDICATORS };
static fmi2Status me_ready(component *c, const char *fn, size_t n, int what)
{
    if (!allowed(c, fn,
                 P_(PH_INITIALIZATION) | P_(PH_EVENT) | P_(PH_CONTINUOUS) | P_(PH_TERMINATED)))
        return fmi2Error;
    if (c->phase == PH_INITIALIZATION && prepare_run(c) != fmi2OK)
        return fmi2Error;
    const size_t expected =
        (size_t)(what == STATES ? cst_state_count(c->m) : cst_event_indicator_count());
    if (n != expected) {
        fmu_log(c, fmi2Error, "logStatusError", "%s: %zu values asked for, the FMU has %zu", fn,
                n, expected);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx)
{
    component *c = comp;
    if (me_ready(c, "fmi2GetDerivatives", nx, STATES) != fmi2OK)
        return fmi2Error;
    if (cst_get_derivatives(c->m, derivatives) != 0)
        return core_error(c, "fmi2GetDerivatives");
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[], size_t ni)
{
    component *c = comp;
    if (me_ready(c, "fmi2GetEventIndicators", ni, INDICATORS) != fmi2OK)
        return fmi2Error;
    if (cst_get_event_indicators(c->m, eventIndicators) != 0)
        return core_error(c, "fmi2GetEventIndicators");
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx)
{
    component *c = comp;
    if (me_ready(c, "fmi2GetContinuousStates", nx, STATES) != fmi2OK)
        return fmi2Error;
    cst_get_state(c->m, x);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[],
                                             size_t nx)
{
    component *c = comp;
    if (!c)
        return fmi2Error;
    if (cst_state_count(c->m) == 0) { /* before initialisation: the declared count */
        for (size_t i = 0; i < nx; i++)
            x_nominal[i] = 1.0;
        return fmi2OK;
    }
    if ((int)nx != cst_state_count(c->m))
        return fail(c, "%s", "fmi2GetNominalsOfContinuousStates: wrong number of states");
    cst_get_state_nominals(c->m, x_nominal);
    return fmi2OK;
}

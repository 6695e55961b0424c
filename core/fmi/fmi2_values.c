/*
 * FMI 2.0 adapter: getting and setting variables by value reference (outputs,
 * inputs, parameters, states and derivatives).
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2_cstsim.h"

/* ---- getting and setting ------------------------------------------------------ */

/* What one fmi2GetReal call reads, each part computed at most once, and only if
 * a value reference asks for it. */
typedef struct readings {
    int have_out, have_x, have_dx, have_belt;
    double out[CST_NUM_OUTPUTS];
    double belt[CST_NUM_BELT_OUTPUTS];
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
    case CST_FMU_BELT_OUTPUT:
        if (!r->have_belt && cst_belt_get_channels(c->m, r->belt) != 0)
            return fmi2Error;
        r->have_belt = 1;
        *value = r->belt[v->id];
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
    if (!fmu_allowed(c, "fmi2GetReal", ANY_PHASE))
        return fmi2Error;
    if (nvr > 0 && (!vr || !value))
        return fmu_fail(c, "%s", "fmi2GetReal: no value references or no place for the values");
    /* initial values asked for: initialise now (again at the exit if the set-up
     * changes in between) */
    if (c->phase == PH_INITIALIZATION && fmu_prepare_run(c) != fmi2OK)
        return fmi2Error;
    const int running = c->phase != PH_INSTANTIATED && cst_state_count(c->m) > 0;
    readings r;
    r.have_out = r.have_x = r.have_dx = r.have_belt = 0;
    for (size_t i = 0; i < nvr; i++) {
        const cst_fmu_var *v = fmu_variable(c, "fmi2GetReal", vr[i], 0);
        if (!v)
            return fmi2Error;
        if (!running && (v->kind == CST_FMU_OUTPUT || v->kind == CST_FMU_BELT_OUTPUT ||
                         v->kind == CST_FMU_STATE || v->kind == CST_FMU_DERIVATIVE)) {
            fmu_log(c, fmi2Error, "logStatusError", "fmi2GetReal: %s is known only from "
                    "fmi2EnterInitializationMode on", v->name);
            return fmi2Error;
        }
        if (get_one(c, v, &value[i], &r) != fmi2OK)
            return fmu_fail(c, "fmi2GetReal: %s", cst_last_error(c->m));
        if (v->kind != CST_FMU_PARAM && v->kind != CST_FMU_INPUT &&
            fmu_finite_values(c, "fmi2GetReal", v->name, &value[i], 1) != fmi2OK)
            return fmi2Error; /* computed by the model, and not finite: never with fmi2OK */
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    component *c = comp;
    if (!fmu_allowed(c, "fmi2GetInteger", ANY_PHASE))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const cst_fmu_var *v = fmu_variable(c, "fmi2GetInteger", vr[i], 1);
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
            return fmu_fail(c, "%s", cst_last_error(c->m));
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
        if (!isfinite(value)) { /* NaN would mean "not given", which a running model cannot be */
            fmu_log(c, fmi2Error, "logStatusError", "%s = %g: the value must be finite", v->name,
                    value);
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
    if (!fmu_allowed(c, "fmi2SetReal",
                 P_(PH_INSTANTIATED) | P_(PH_INITIALIZATION) | P_(PH_STEP) | P_(PH_EVENT) |
                     P_(PH_CONTINUOUS)))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const cst_fmu_var *v = fmu_variable(c, "fmi2SetReal", vr[i], 0);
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
    if (!fmu_allowed(c, "fmi2SetInteger", P_(PH_INSTANTIATED) | P_(PH_INITIALIZATION)))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const cst_fmu_var *v = fmu_variable(c, "fmi2SetInteger", vr[i], 1);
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

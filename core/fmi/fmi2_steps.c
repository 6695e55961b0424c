/*
 * FMI 2.0 adapter: Co-Simulation steps and statuses, and the Model Exchange
 * calls (event mode, continuous-time mode, states, derivatives, event
 * indicators).
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2_cstsim.h"

/* ---- co-simulation -------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fmu_fail(comp, "%s", "input derivatives are not supported (inputs are held per step)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fmu_fail(comp, "%s", "output derivatives are not provided");
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    component *c = comp;
    if (!fmu_allowed(c, "fmi2DoStep", P_(PH_STEP)))
        return fmi2Error;
    const double t = cst_get_time(c->m);
    if (fabs(currentCommunicationPoint - t) > 1e-9 * (1.0 + fabs(t))) {
        fmu_log(c, fmi2Error, "logStatusError", "fmi2DoStep from %.17g, but the FMU is at %.17g",
             currentCommunicationPoint, t);
        return fmi2Error;
    }
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize)) {
        fmu_log(c, fmi2Error, "logStatusError",
                "fmi2DoStep: the step size must be finite and > 0, not %g", communicationStepSize);
        return fmi2Error;
    }
    const double t_end = currentCommunicationPoint + communicationStepSize;
    if (!(fabs(t_end) <= CST_TIME_LIMIT)) { /* refused before the core is touched */
        fmu_log(c, fmi2Error, "logStatusError",
                "fmi2DoStep: a step of %g s from t = %g s ends beyond the time limit of +-%g s",
                communicationStepSize, currentCommunicationPoint, CST_TIME_LIMIT);
        return fmi2Error;
    }
    /* the core's step budget bounds the call; a failed step leaves the state
     * undefined (fmi2Error), to be restored or reset */
    if (cst_advance(c->m, t_end) != 0)
        return fmu_core_error(c, "fmi2DoStep");
    if (fmu_check_finite(c, "fmi2DoStep") != fmi2OK)
        return fmi2Error;
    fmu_check_table_edge(c);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp)
{
    return fmu_fail(comp, "%s", "fmi2CancelStep: steps are never asynchronous");
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return fmu_fail(comp, "%s", "fmi2GetStatus: steps are never asynchronous");
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value)
{
    component *c = comp;
    if (s == fmi2LastSuccessfulTime && c) {
        *value = cst_get_time(c->m);
        return fmi2OK;
    }
    return fmu_fail(comp, "%s", "fmi2GetRealStatus: only fmi2LastSuccessfulTime");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return fmu_fail(comp, "%s", "fmi2GetIntegerStatus: not provided");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)s;
    (void)value;
    return fmu_fail(comp, "%s", "fmi2GetBooleanStatus: not provided");
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return fmu_fail(comp, "%s", "fmi2GetStringStatus: not provided");
}

/* ---- model exchange ----------------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component comp)
{
    component *c = comp;
    if (!fmu_allowed(c, "fmi2EnterEventMode", P_(PH_EVENT) | P_(PH_CONTINUOUS)))
        return fmi2Error;
    c->phase = PH_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info)
{
    component *c = comp;
    if (!fmu_allowed(c, "fmi2NewDiscreteStates", P_(PH_EVENT)))
        return fmi2Error;
    int changed = 0;
    if (cst_update_discrete(c->m, &changed) != 0)
        return fmu_core_error(c, "fmi2NewDiscreteStates");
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
    if (!fmu_allowed(c, "fmi2EnterContinuousTimeMode", P_(PH_EVENT)))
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
    if (!fmu_allowed(c, "fmi2CompletedIntegratorStep", P_(PH_CONTINUOUS)))
        return fmi2Error;
    if (cst_completed_step(c->m) != 0)
        return fmu_core_error(c, "fmi2CompletedIntegratorStep");
    fmu_check_table_edge(c);
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time)
{
    component *c = comp;
    if (!fmu_allowed(c, "fmi2SetTime", P_(PH_EVENT) | P_(PH_CONTINUOUS)))
        return fmi2Error;
    if (cst_set_time(c->m, time) != 0) /* a bad argument: the instance goes on */
        return fmu_fail(c, "fmi2SetTime: %s", cst_last_error(c->m));
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx)
{
    component *c = comp;
    if (!fmu_allowed(c, "fmi2SetContinuousStates", P_(PH_EVENT) | P_(PH_CONTINUOUS)))
        return fmi2Error;
    if (!x || (int)nx != cst_state_count(c->m))
        return fmu_fail(c, "%s", "fmi2SetContinuousStates: wrong number of states");
    if (cst_set_state(c->m, x) != 0) /* a bad argument: the instance goes on */
        return fmu_fail(c, "fmi2SetContinuousStates: %s", cst_last_error(c->m));
    return fmi2OK;
}

/* The preamble of the Model Exchange getters: the right phase (initialising the
 * model in initialisation mode) and the right number of values. */
enum { STATES, INDICATORS };
static fmi2Status me_ready(component *c, const char *fn, size_t n, int what)
{
    if (!fmu_allowed(c, fn,
                 P_(PH_INITIALIZATION) | P_(PH_EVENT) | P_(PH_CONTINUOUS) | P_(PH_TERMINATED)))
        return fmi2Error;
    if (c->phase == PH_INITIALIZATION && fmu_prepare_run(c) != fmi2OK)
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
        return fmu_core_error(c, "fmi2GetDerivatives");
    return fmu_finite_values(c, "fmi2GetDerivatives", "a derivative", derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[], size_t ni)
{
    component *c = comp;
    if (me_ready(c, "fmi2GetEventIndicators", ni, INDICATORS) != fmi2OK)
        return fmi2Error;
    if (cst_get_event_indicators(c->m, eventIndicators) != 0)
        return fmu_core_error(c, "fmi2GetEventIndicators");
    return fmu_finite_values(c, "fmi2GetEventIndicators", "an event indicator", eventIndicators,
                             ni);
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
        return fmu_fail(c, "%s", "fmi2GetNominalsOfContinuousStates: wrong number of states");
    cst_get_state_nominals(c->m, x_nominal);
    return fmi2OK;
}

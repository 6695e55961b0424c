/*
 * FMI 2.0 adapter: FMU state get, set, free and (de)serialise, on top of the
 * core's cst_state_save / cst_state_restore.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2_cstsim.h"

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
    if (!fmu_allowed(c, "fmi2GetFMUstate", ANY_PHASE))
        return fmi2Error;
    const size_t n = cst_state_size(c->m);
    saved *s = *state;
    if (!s || s->size < n) {
        free(s);
        s = malloc(sizeof *s + n);
        if (!s)
            return fmu_fail(c, "%s", "out of memory");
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
        return fmu_fail(c, "%s", "could not save the state");
    }
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state)
{
    component *c = comp;
    const saved *s = state;
    if (!fmu_allowed(c, "fmi2SetFMUstate", ANY_PHASE))
        return fmi2Error;
    if (!s)
        return fmu_fail(c, "%s", "fmi2SetFMUstate: no state given");
    if (strcmp(s->guid, CST_FMU_GUID) != 0 || s->type != (int)c->type)
        return fmu_fail(c, "%s", "fmi2SetFMUstate: the state belongs to another FMU or interface");
    if (cst_state_restore(c->m, s->data, s->size) != 0)
        return fmu_core_error(c, "restoring the FMU state");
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
        return fmu_fail(c, "%s", "fmi2SerializeFMUstate: buffer too small");
    memcpy(bytes, s, sizeof *s + s->size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state)
{
    component *c = comp;
    if (size < sizeof(saved))
        return fmu_fail(c, "%s", "fmi2DeSerializeFMUstate: too few bytes");
    saved head;
    memcpy(&head, bytes, sizeof head);
    if (memchr(head.guid, 0, sizeof head.guid) == NULL || strcmp(head.guid, CST_FMU_GUID) != 0)
        return fmu_fail(c, "%s", "fmi2DeSerializeFMUstate: the bytes are not a state of this FMU "
                             "(another GUID)");
    if (sizeof head + head.size != size)
        return fmu_fail(c, "%s", "fmi2DeSerializeFMUstate: the state has the wrong size");
    saved *s = malloc(size);
    if (!s)
        return fmu_fail(c, "%s", "out of memory");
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
    return fmu_fail(comp, "%s", "directional derivatives are not provided");
}

/*
 * FMI 2.0 adapter: FMU state get, set, free and (de)serialise, on top of the
 * core's cst_state_save / cst_state_restore.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_cstsim.h"

/* ---- FMU state ---------------------------------------------------------------- */

/* A saved FMU state; serialised as these bytes, so it is read back only by
 * the same FMU (same GUID) on the same platform.  The checksum covers every
 * byte (with the checksum itself as zero): a state changed anywhere after it
 * was saved is refused whole, before anything of the instance is touched. */
typedef struct saved {
    char guid[40];
    int type;
    size_t size;
    enum phase phase;
    unsigned version;
    double inputs[CST_FMU_N_INPUTS > 0 ? CST_FMU_N_INPUTS : 1];
    double rtol, start_time;
    uint64_t checksum;
    unsigned char data[];
} saved;

#define SAVED_VERSION 2u

/* FNV-1a, 64 bits, over the header (checksum as zero) and the data. */
static uint64_t checksum_of(const saved *s)
{
    saved head;
    memcpy(&head, s, sizeof head);
    head.checksum = 0;
    uint64_t h = 14695981039346656037ull;
    const unsigned char *b = (const unsigned char *)&head;
    for (size_t i = 0; i < sizeof head; i++)
        h = (h ^ b[i]) * 1099511628211ull;
    for (size_t i = 0; i < s->size; i++)
        h = (h ^ s->data[i]) * 1099511628211ull;
    return h;
}

/* The phases an instance of the type may be saved in. */
static int phase_fits(int type, int phase)
{
    switch (phase) {
    case PH_INSTANTIATED:
    case PH_INITIALIZATION:
    case PH_TERMINATED:
    case PH_ERROR: /* the model restored is whole: the importer may reset it */
        return 1;
    case PH_STEP:
        return type == fmi2CoSimulation;
    case PH_EVENT:
    case PH_CONTINUOUS:
        return type == fmi2ModelExchange;
    default: /* not a phase */
        return 0;
    }
}

/* Why the header of a saved state (size bytes in all) cannot be restored
 * into c, or NULL. */
static const char *refuse_header(const component *c, const saved *s, size_t size)
{
    if (size < sizeof *s)
        return "too few bytes for a saved state";
    if (memchr(s->guid, 0, sizeof s->guid) == NULL || strcmp(s->guid, CST_FMU_GUID) != 0)
        return "the bytes are not a state of this FMU (another GUID)";
    if (s->version != SAVED_VERSION)
        return "the state was saved by another version of this FMU";
    if (s->size > size - sizeof *s || sizeof *s + s->size != size)
        return "the state has the wrong size";
    if (checksum_of(s) != s->checksum)
        return "the state's checksum does not match: it was changed after it was saved";
    if (s->type != (int)c->type)
        return "the state belongs to the other interface (Co-Simulation / Model Exchange)";
    if (!phase_fits(s->type, (int)s->phase))
        return "the state's phase is not one an instance can be saved in";
    for (int k = 0; k < CST_FMU_N_INPUTS; k++)
        if (!isfinite(s->inputs[k]) || fabs(s->inputs[k]) > CST_PLAUSIBLE_MAX)
            return "an input of the state is not finite or beyond physical plausibility";
    if (!(s->rtol > 0.0 && s->rtol < 1.0) || !isfinite(s->start_time) ||
        fabs(s->start_time) > CST_TIME_LIMIT)
        return "the state's tolerance or start time is out of range";
    return NULL;
}

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state)
{
    component *c = comp;
    if (!fmu_allowed(c, "fmi2GetFMUstate", ANY_PHASE))
        return fmi2Error;
    if (!state)
        return fmu_fail(c, "%s", "fmi2GetFMUstate: no place for the state given");
    const size_t n = cst_state_size(c->m);
    saved *s = *state;
    if (!s || s->size < n) {
        free(s);
        *state = NULL;
        s = malloc(sizeof *s + n);
        if (!s)
            return fmu_fail(c, "%s", "out of memory");
    }
    memset(s, 0, sizeof *s); /* the padding too: the checksum covers it */
    strncpy(s->guid, CST_FMU_GUID, sizeof s->guid - 1);
    s->type = (int)c->type;
    s->size = n;
    s->phase = c->phase;
    s->version = SAVED_VERSION;
    memcpy(s->inputs, c->inputs, sizeof s->inputs);
    s->rtol = c->rtol;
    s->start_time = c->start_time;
    if (cst_state_save(c->m, s->data, n) != 0) {
        free(s);
        *state = NULL;
        return fmu_fail(c, "%s", "could not save the state");
    }
    s->checksum = checksum_of(s);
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
    const char *why = refuse_header(c, s, sizeof *s + s->size);
    if (why)
        return fmu_fail(c, "fmi2SetFMUstate: %s; the instance is unchanged", why);
    /* the core checks every count and number, and keeps the model as it was
     * if it refuses the state */
    if (cst_state_restore(c->m, s->data, s->size) != 0) {
        fmu_log(c, fmi2Error, "logStatusError",
                "fmi2SetFMUstate: %s; the instance is unchanged", cst_last_error(c->m));
        return fmi2Error;
    }
    memcpy(c->inputs, s->inputs, sizeof c->inputs);
    c->rtol = s->rtol;
    c->start_time = s->start_time;
    c->phase = s->phase;
    c->dirty = c->phase == PH_INSTANTIATED || c->phase == PH_INITIALIZATION;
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
    component *c = comp;
    const saved *s = state;
    if (!s || !size)
        return fmu_fail(c, "%s", "fmi2SerializedFMUstateSize: no state given");
    *size = sizeof *s + s->size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size)
{
    component *c = comp;
    const saved *s = state;
    if (!s || !bytes || size < sizeof *s + s->size)
        return fmu_fail(c, "%s", "fmi2SerializeFMUstate: no state, or the buffer is too small");
    memcpy(bytes, s, sizeof *s + s->size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state)
{
    component *c = comp;
    if (!c || !state)
        return fmi2Error;
    if (!bytes || size < sizeof(saved))
        return fmu_fail(c, "%s", "fmi2DeSerializeFMUstate: too few bytes for a saved state");
    saved *s = malloc(size);
    if (!s)
        return fmu_fail(c, "%s", "out of memory");
    memcpy(s, bytes, size); /* aligned, for the checks */
    const char *why = refuse_header(c, s, size);
    if (why) {
        free(s);
        return fmu_fail(c, "fmi2DeSerializeFMUstate: %s", why);
    }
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

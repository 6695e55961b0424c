/*
 * FMU fuzz driver: seeded random sequences of FMI 2.0 calls against one FMU binary.
 *
 *   fmu_fuzz SO VARS GUID FIRST COUNT [--trace]
 *
 * SO is the FMU's binaries/linux64/<id>.so, VARS a table of its variables written by
 * the test (one line each: vr, R|I, causality, variability, start, name), GUID the
 * GUID of its modelDescription.xml. Sequence k (FIRST <= k < FIRST + COUNT) is
 * generated from seed k alone; even seeds use Co-Simulation, odd ones Model Exchange.
 *
 * Every sequence runs in a child process (fork), so that a crash or a hang is
 * counted, with its seed and the call it happened in, instead of ending the run. The
 * child publishes the call it is in through shared memory; the parent kills a child
 * that stays in one call longer than CALL_TIMEOUT (or FAST_TIMEOUT once that class
 * of call hung twice).
 *
 * Output (stdout), one line each, fields separated by tabs:
 *   SEQ  seed  ok|crash|hang  calls  detail  taint-class  taint  last-restore
 *   FIND seed  kind  key  detail         (written by the child as it finds it)
 * kinds: nan-ok (a non-finite value returned with fmi2OK), ok-refused (fmi2OK for a
 * value the FMU must refuse), corrupt-accepted (a corrupted saved state restored with
 * fmi2OK). With --trace the calls of each sequence are printed to stderr.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <float.h>
#include <limits.h>
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "fmi2Functions.h"

#define CALL_TIMEOUT 0.5
#define FAST_TIMEOUT 0.15
#define MAX_VARS 512
#define N_SLOTS 3

/* ---- the FMU's functions ---------------------------------------------------------- */

static struct {
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetDebugLoggingTYPE *SetDebugLogging;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2GetDirectionalDerivativeTYPE *GetDirectionalDerivative;
    fmi2DoStepTYPE *DoStep;
    fmi2CancelStepTYPE *CancelStep;
    fmi2GetStatusTYPE *GetStatus;
    fmi2GetRealStatusTYPE *GetRealStatus;
    fmi2SetRealInputDerivativesTYPE *SetRealInputDerivatives;
    fmi2EnterEventModeTYPE *EnterEventMode;
    fmi2NewDiscreteStatesTYPE *NewDiscreteStates;
    fmi2EnterContinuousTimeModeTYPE *EnterContinuousTimeMode;
    fmi2CompletedIntegratorStepTYPE *CompletedIntegratorStep;
    fmi2SetTimeTYPE *SetTime;
    fmi2SetContinuousStatesTYPE *SetContinuousStates;
    fmi2GetDerivativesTYPE *GetDerivatives;
    fmi2GetEventIndicatorsTYPE *GetEventIndicators;
    fmi2GetContinuousStatesTYPE *GetContinuousStates;
    fmi2GetNominalsOfContinuousStatesTYPE *GetNominalsOfContinuousStates;
} F;

static void *sym(void *so, const char *name)
{
    void *p = dlsym(so, name);
    if (!p) {
        fprintf(stderr, "fmu_fuzz: %s not found: %s\n", name, dlerror());
        exit(3);
    }
    return p;
}

static void load(const char *path)
{
    void *so = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!so) {
        fprintf(stderr, "fmu_fuzz: cannot load %s: %s\n", path, dlerror());
        exit(3);
    }
#define L(n) F.n = (fmi2##n##TYPE *)sym(so, "fmi2" #n)
    L(Instantiate); L(FreeInstance); L(SetDebugLogging); L(SetupExperiment);
    L(EnterInitializationMode); L(ExitInitializationMode); L(Terminate); L(Reset);
    L(GetReal); L(GetInteger); L(GetBoolean); L(SetReal); L(SetInteger); L(SetBoolean);
    L(GetFMUstate); L(SetFMUstate); L(FreeFMUstate); L(SerializedFMUstateSize);
    L(SerializeFMUstate); L(DeSerializeFMUstate); L(GetDirectionalDerivative); L(DoStep);
    L(CancelStep); L(GetStatus); L(GetRealStatus); L(SetRealInputDerivatives);
    L(EnterEventMode); L(NewDiscreteStates); L(EnterContinuousTimeMode);
    L(CompletedIntegratorStep); L(SetTime); L(SetContinuousStates); L(GetDerivatives);
    L(GetEventIndicators); L(GetContinuousStates); L(GetNominalsOfContinuousStates);
#undef L
}

/* ---- variables --------------------------------------------------------------------- */

typedef struct {
    unsigned vr;
    int integer;
    char causality[16], variability[16], name[96];
    double start;
} var;

static var V[MAX_VARS];
static int NV, N_STATES, N_REAL;
static fmi2ValueReference REAL_VRS[MAX_VARS], INT_VRS[MAX_VARS];
static int N_INT;

static void read_vars(const char *path)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "fmu_fuzz: cannot read %s\n", path);
        exit(3);
    }
    char type[4];
    while (NV < MAX_VARS && fscanf(f, "%u %3s %15s %15s %lf %95s", &V[NV].vr, type,
                                   V[NV].causality, V[NV].variability, &V[NV].start,
                                   V[NV].name) == 6) {
        V[NV].integer = type[0] == 'I';
        if (V[NV].integer)
            INT_VRS[N_INT++] = V[NV].vr;
        else
            REAL_VRS[N_REAL++] = V[NV].vr;
        if (!strncmp(V[NV].name, "state.", 6))
            N_STATES++;
        NV++;
    }
    fclose(f);
}

static const var *var_of(unsigned vr)
{
    for (int i = 0; i < NV; i++)
        if (V[i].vr == vr)
            return &V[i];
    return NULL;
}

/* ---- random numbers (splitmix64) ---------------------------------------------------- */

static uint64_t rs;
static uint64_t rnd(void)
{
    uint64_t z = (rs += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}
static int below(int n) { return n > 0 ? (int)(rnd() % (uint64_t)n) : 0; }
static double unit(void) { return (double)(rnd() >> 11) / 9007199254740992.0; }
static int chance(double p) { return unit() < p; }

/* ---- shared progress, the log callback --------------------------------------------- */

typedef struct {
    long seed;
    int calls;
    double since;    /* monotonic time the current call began */
    char call[160];  /* what it is: function and argument class */
    char taint[128]; /* the last hostile thing the sequence did, as a class */
    char taint_detail[160]; /* and in full */
    char state_op[128]; /* the last restore of a saved state and how it went */
} progress;

static progress *P;
static int TRACE;
static long SEED;
#define TAINT (P->taint)

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void enter(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(P->call, sizeof P->call, fmt, ap);
    va_end(ap);
    P->since = now();
    P->calls++;
    if (TRACE)
        fprintf(stderr, "  %3d %s\n", P->calls, P->call);
}

static void find(const char *kind, const char *key, const char *fmt, ...)
{
    char detail[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(detail, sizeof detail, fmt, ap);
    va_end(ap);
    printf("FIND\t%ld\t%s\t%s\t%s\n", SEED, kind, key, detail);
    fflush(stdout);
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    char buf[1024];
    va_list ap;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message ? message : "(null)", ap);
    va_end(ap);
    if (TRACE)
        fprintf(stderr, "      log %s %d %s: %s\n", name ? name : "?", (int)status,
                category ? category : "?", buf);
}

static fmi2CallbackFunctions CALLBACKS = {logger, calloc, free, NULL, NULL};

/* ---- hostile values ------------------------------------------------------------------ */

static const char *value_class(double x)
{
    if (isnan(x))
        return "nan";
    if (isinf(x))
        return "inf";
    if (fabs(x) >= 1e300)
        return "1e308";
    if (fabs(x) >= 1e4)
        return "huge";
    return "finite";
}

static const char *set_class(double x, double start)
{
    if (!isfinite(x) || fabs(x) >= 1e300)
        return value_class(x);
    if (x == start)
        return "start value";
    if (x == 0.0)
        return "zero";
    if (fabs(x) < 1e-300)
        return "denormal";
    if ((x < 0) != (start < 0))
        return "sign changed";
    if (fabs(x) >= 1e6 * fabs(start) && fabs(x) > 1e3)
        return "huge";
    return "other finite";
}

static void taint(const char *cls, const char *fmt, ...)
{
    snprintf(P->taint, sizeof P->taint, "%s", cls);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(P->taint_detail, sizeof P->taint_detail, fmt, ap);
    va_end(ap);
}

static double hostile(const var *v)
{
    switch (below(14)) {
    case 0: return NAN;
    case 1: return INFINITY;
    case 2: return -INFINITY;
    case 3: return 1e308;
    case 4: return -1e308;
    case 5: return 0.0;
    case 6: return -1.0;
    case 7: return 5e-324;
    case 8: return 1e20;
    case 9: return -v->start;
    case 10: return v->start * 1e6;
    case 11: return v->start * (0.5 + unit());
    case 12: return v->start == 0 ? 1.0 : v->start * 1e-6;
    default: return v->start;
    }
}

static double step_size(void)
{
    if (chance(0.96))
        return exp(log(1e-3) + unit() * (log(5.0) - log(1e-3)));
    /* the hostile sizes; inf and 1e300 hang today, so they are drawn rarely */
    static const double H[] = {0.0, -1.0, -1e-300, NAN, -INFINITY, 1e-300, 5e-324, 1e-12,
                               INFINITY, 1e300, 1e5};
    const int n = sizeof H / sizeof H[0];
    int i = below(n);
    if (i >= n - 3 && chance(0.8))
        i = below(n - 3);
    return H[i];
}

/* ---- state corruption -------------------------------------------------------------- */

/* The serialised state of this adapter: a header (GUID[40], type, size, phase at byte
 * 56, inputs, rtol, start time) and the core's state (magic, version, counts, ...).
 * Corruptions aim at the header fields and the counts as well as at random bytes. */
static const char *corrupt(unsigned char *b, size_t *n, size_t cap)
{
    const size_t size = *n;
    if (size < 64)
        return "none";
    int pick = below(16);
    if (pick >= 13)
        pick = pick == 13 ? 0 : 4; /* the phase and the counts, twice as often */
    switch (pick) {
    case 0: {
        const int v[] = {1000, -1, 7, 6, 5, 2, INT_MAX, INT_MIN};
        int x = v[below(8)];
        memcpy(b + 56, &x, sizeof x);
        return "header.phase";
    }
    case 1: {
        int x = below(4) - 1;
        memcpy(b + 40, &x, sizeof x);
        return "header.type";
    }
    case 2: {
        size_t x = (size_t)rnd();
        memcpy(b + 48, &x, sizeof x);
        return "header.size";
    }
    case 3:
        b[below(40)] ^= (unsigned char)(1 + below(255));
        return "header.guid";
    case 4: {
        const int v[] = {-1, 1000000, INT_MAX, INT_MIN, 5000, 65};
        int x = v[below(6)];
        /* the event log closes the state: its count k, then k times and k kinds
         * (12 bytes an event); find the k that fits */
        size_t off = 0;
        for (int k = 0; k < 2000 && size >= 68 + 12 * (size_t)k; k++) {
            int got;
            memcpy(&got, b + size - 4 - 12 * (size_t)k, sizeof got);
            if (got == k) {
                off = size - 4 - 12 * (size_t)k;
                break;
            }
        }
        if (!off || chance(0.3))
            off = 64 + 4 * (size_t)below((int)((size - 68) / 4)); /* any int-aligned place */
        const int is_count = off == size - 4 - 12 * (size_t)((size - 4 - off) / 12) &&
                             (size - 4 - off) % 12 == 0;
        memcpy(b + off, &x, sizeof x);
        return is_count ? "data.event-count" : "data.int";
    }
    case 5:
    case 6: {
        const double v[] = {NAN, INFINITY, -INFINITY, 1e308, -1e308, 5e-324};
        double x = v[below(6)];
        size_t off = 64 + 8 * (size_t)below((int)((size - 72) / 8));
        memcpy(b + off, &x, sizeof x);
        return "data.number";
    }
    case 7: {
        int k = 1 + below(8);
        for (int i = 0; i < k; i++)
            b[64 + (size_t)below((int)(size - 64))] ^= (unsigned char)(1 + below(255));
        return "data.bytes";
    }
    case 8:
        for (size_t i = 64; i < size; i++)
            b[i] = (unsigned char)rnd();
        return "data.random";
    case 9:
        *n = 64 + (size_t)below((int)(size - 64));
        return "truncated";
    case 10:
        if (cap > size) {
            memset(b + size, 0, cap - size);
            *n = size + 1 + (size_t)below((int)(cap - size - 1));
        }
        return "too-long";
    case 11:
        for (size_t i = 0; i < size; i++)
            b[i] = (unsigned char)rnd();
        return "random";
    default: {
        /* a consistent header with a different size field and a matching length */
        size_t x = (size_t)below(64);
        memcpy(b + 48, &x, sizeof x);
        *n = 56 + sizeof(size_t) + (size_t)below(200);
        return "header.size-and-length";
    }
    }
}

/* ---- one sequence ------------------------------------------------------------------- */

enum { PH_INST, PH_INIT, PH_RUN, PH_TERM, PH_NONE };

typedef struct {
    fmi2Component c;
    int me; /* Model Exchange */
    int phase; /* what the driver believes */
    double t;
    fmi2FMUstate slot[N_SLOTS];
    unsigned char *ser[N_SLOTS];
    size_t ser_n[N_SLOTS];
    const char *ser_corrupt[N_SLOTS];
} seq;

static void check_values(seq *s, const char *after)
{
    static fmi2Real val[MAX_VARS];
    enter("fmi2GetReal(all %d)", N_REAL);
    const fmi2Status st = F.GetReal(s->c, REAL_VRS, (size_t)N_REAL, val);
    if (st != fmi2OK)
        return;
    char names[300] = "";
    int bad = 0;
    for (int i = 0; i < N_REAL; i++) {
        if (isfinite(val[i]))
            continue;
        const var *v = var_of(REAL_VRS[i]);
        if (bad++ < 6 && strlen(names) < 200) {
            strcat(names, bad > 1 ? ", " : "");
            strcat(names, v ? v->name : "?");
        }
    }
    if (bad) {
        char key[256];
        snprintf(key, sizeof key, "fmi2GetReal gives NaN/inf with fmi2OK (%s) after %s",
                 s->me ? "ME" : "CS", TAINT);
        find("nan-ok", key, "%d variables, e.g. %s (%s; %s)", bad, names, after, P->taint_detail);
    }
}

static void set_real(seq *s)
{
    const var *v = &V[below(NV)];
    fmi2ValueReference vr = v->vr;
    if (chance(0.03))
        vr = (fmi2ValueReference)(chance(0.5) ? 0u : (unsigned)rnd());
    const double x = chance(0.6) ? hostile(v) : v->start;
    enter("fmi2SetReal(%s [vr %u] = %.17g)", v->name, (unsigned)vr, x);
    const fmi2Integer ix = isfinite(x) && fabs(x) < 2e9 ? (fmi2Integer)x : (x > 0 ? INT_MAX : INT_MIN);
    const fmi2Status st = v->integer ? F.SetInteger(s->c, &vr, 1, &ix) : F.SetReal(s->c, &vr, 1, &x);
    const char *vc = set_class(x, v->start);
    if (strcmp(vc, "start value") && strcmp(vc, "other finite") && st == fmi2OK) {
        char cls[128];
        snprintf(cls, sizeof cls, "SetReal(%s = %s)", v->causality, vc);
        taint(cls, "SetReal(%s = %.6g)", v->name, x);
    }
    if (st == fmi2OK && !v->integer && vr == v->vr && !isfinite(x)) {
        char key[256];
        snprintf(key, sizeof key, "fmi2SetReal of %s returns fmi2OK %s (%s)", value_class(x),
                 s->phase >= PH_RUN ? "after initialisation" : "before initialisation",
                 s->me ? "ME" : "CS");
        find("ok-refused", key, "%s %s %s", v->causality, v->variability, v->name);
    }
}

static void do_step(seq *s)
{
    double h = step_size();
    double t = chance(0.95) ? s->t : (chance(0.5) ? s->t + 1.0 : NAN);
    enter("fmi2DoStep(%.17g, %.17g) [h %s]", t, h, value_class(h));
    if (!isfinite(h) || h <= 0 || h > 1e4)
        taint("DoStep(hostile h)", "DoStep(h = %g)", h);
    const fmi2Status st = F.DoStep(s->c, t, h, fmi2True);
    if (st == fmi2OK) {
        if (!(isfinite(h) && h > 0)) {
            char key[200];
            snprintf(key, sizeof key, "fmi2DoStep with step %s returns fmi2OK", value_class(h));
            find("ok-refused", key, "h = %g", h);
        }
        s->t = t + h;
    } else if (st == fmi2Error) {
        fmi2Real last = s->t;
        enter("fmi2GetRealStatus(LastSuccessfulTime)");
        if (F.GetRealStatus(s->c, fmi2LastSuccessfulTime, &last) == fmi2OK)
            s->t = last;
    }
    if (st == fmi2OK && chance(0.6))
        check_values(s, "after fmi2DoStep");
}

static void me_step(seq *s)
{
    static double x[64], dx[64];
    const int n = N_STATES < 64 ? N_STATES : 64;
    enter("fmi2GetContinuousStates(%d)", n);
    if (F.GetContinuousStates(s->c, x, (size_t)n) != fmi2OK)
        return;
    enter("fmi2GetDerivatives(%d)", n);
    if (F.GetDerivatives(s->c, dx, (size_t)n) != fmi2OK)
        return;
    double h = chance(0.95) ? 1e-3 * (1 + below(100)) : step_size();
    int bad = 0;
    for (int i = 0; i < n; i++) {
        x[i] += h * dx[i];
        bad |= !isfinite(dx[i]);
    }
    if (bad) {
        char key[200];
        snprintf(key, sizeof key, "fmi2GetDerivatives gives NaN/inf with fmi2OK after %s", TAINT);
        find("nan-ok", key, "t = %g (%s)", s->t, P->taint_detail);
    }
    if (chance(0.03)) {
        const int i = below(n > 0 ? n : 1);
        x[i] = chance(0.5) ? NAN : 1e308;
        taint(isnan(x[i]) ? "SetContinuousStates(nan)" : "SetContinuousStates(1e308)",
              "SetContinuousStates(x[%d] = %g)", i, x[i]);
    }
    const double t = s->t + h;
    enter("fmi2SetTime(%.17g)", t);
    const fmi2Status st_t = F.SetTime(s->c, t);
    if (st_t == fmi2OK && !isfinite(t)) {
        find("ok-refused", "fmi2SetTime of a non-finite time returns fmi2OK", "t = %g", t);
    }
    if (st_t == fmi2OK)
        s->t = t;
    enter("fmi2SetContinuousStates(%d)", n);
    const fmi2Status st = F.SetContinuousStates(s->c, x, (size_t)n);
    int nonfinite = 0;
    for (int i = 0; i < n; i++)
        nonfinite |= !isfinite(x[i]);
    if (st == fmi2OK && nonfinite)
        find("ok-refused", "fmi2SetContinuousStates of NaN/inf returns fmi2OK", "t = %g", s->t);
    fmi2Boolean ev = 0, term = 0;
    enter("fmi2CompletedIntegratorStep");
    F.CompletedIntegratorStep(s->c, fmi2True, &ev, &term);
    if (chance(0.3)) {
        static double z[64];
        enter("fmi2GetEventIndicators");
        F.GetEventIndicators(s->c, z, (size_t)(below(3) == 0 ? below(10) : 0));
    }
    if (chance(0.5))
        check_values(s, "after an ME step");
}

static void state_op(seq *s)
{
    const int k = below(N_SLOTS);
    switch (below(9)) {
    case 0:
    case 1:
        enter("fmi2GetFMUstate(slot %d%s)", k, s->slot[k] ? ", reused" : "");
        F.GetFMUstate(s->c, &s->slot[k]);
        break;
    case 2: {
        enter("fmi2SetFMUstate(slot %d%s)", k, s->slot[k] ? "" : ", NULL");
        const fmi2Status st = F.SetFMUstate(s->c, s->slot[k]);
        if (st == fmi2OK && s->ser_corrupt[k] && strcmp(s->ser_corrupt[k], "none")) {
            char key[200];
            snprintf(key, sizeof key, "a state corrupted at %s is restored with fmi2OK",
                     s->ser_corrupt[k]);
            find("corrupt-accepted", key, "slot %d", k);
            taint("SetFMUstate(corrupted state)", "SetFMUstate(corrupted %s)", s->ser_corrupt[k]);
        }
        if (st == fmi2OK && s->ser_corrupt[k])
            s->phase = PH_RUN; /* the saved phase, whatever it is */
        if (st == fmi2OK && chance(0.8))
            check_values(s, "after fmi2SetFMUstate");
        break;
    }
    case 3:
        enter("fmi2FreeFMUstate(slot %d%s)", k, s->slot[k] ? "" : ", NULL");
        F.FreeFMUstate(s->c, &s->slot[k]);
        s->ser_corrupt[k] = NULL;
        break;
    case 4: {
        if (!s->slot[k])
            break;
        size_t n = 0;
        enter("fmi2SerializedFMUstateSize(slot %d)", k);
        if (F.SerializedFMUstateSize(s->c, s->slot[k], &n) != fmi2OK || n == 0 || n > (1u << 26))
            break;
        free(s->ser[k]);
        s->ser[k] = malloc(n + 256);
        s->ser_n[k] = n;
        enter("fmi2SerializeFMUstate(slot %d, %zu bytes)", k, n);
        if (F.SerializeFMUstate(s->c, s->slot[k], (fmi2Byte *)s->ser[k], chance(0.05) ? n / 2 : n) !=
            fmi2OK)
            s->ser_n[k] = 0;
        break;
    }
    default: {
        if (!s->ser[k] || !s->ser_n[k] || chance(0.5)) {
            /* save, serialise now: the round trip below needs the bytes */
            enter("fmi2GetFMUstate(slot %d) for serialising", k);
            if (F.GetFMUstate(s->c, &s->slot[k]) != fmi2OK)
                break;
            size_t m = 0;
            enter("fmi2SerializedFMUstateSize(slot %d)", k);
            if (F.SerializedFMUstateSize(s->c, s->slot[k], &m) != fmi2OK || !m || m > (1u << 26))
                break;
            free(s->ser[k]);
            s->ser[k] = malloc(m + 256);
            s->ser_n[k] = m;
            enter("fmi2SerializeFMUstate(slot %d, %zu bytes)", k, m);
            if (F.SerializeFMUstate(s->c, s->slot[k], (fmi2Byte *)s->ser[k], m) != fmi2OK) {
                s->ser_n[k] = 0;
                break;
            }
        }
        size_t n = s->ser_n[k];
        unsigned char *b = malloc(n + 256);
        memcpy(b, s->ser[k], n);
        const char *how = chance(0.25) ? "none" : corrupt(b, &n, n + 256);
        if (n == s->ser_n[k] && !memcmp(b, s->ser[k], n))
            how = "none"; /* the corruption happened to write what was there */
        enter("fmi2DeSerializeFMUstate(slot %d, %zu bytes, corrupted: %s)", k, n, how);
        const fmi2Status st = F.DeSerializeFMUstate(s->c, (const fmi2Byte *)b, n, &s->slot[k]);
        /* a refused deserialisation leaves the instance alone: not what a crash follows */
        s->ser_corrupt[k] = st == fmi2OK ? how : NULL;
        free(b);
        if (st == fmi2OK && chance(0.8)) {
            enter("fmi2SetFMUstate(slot %d, deserialised, corrupted: %s)", k, how);
            const fmi2Status st2 = F.SetFMUstate(s->c, s->slot[k]);
            if (strcmp(how, "none")) /* the last corrupted restore is what a crash follows */
                snprintf(P->state_op, sizeof P->state_op,
                         "restore of a state corrupted at %s: %s", how,
                         st2 == fmi2OK ? "fmi2OK" : "refused");
            if (st2 == fmi2OK && strcmp(how, "none")) {
                char key[200];
                snprintf(key, sizeof key, "a state corrupted at %s is restored with fmi2OK",
                         how);
                find("corrupt-accepted", key, "slot %d", k);
                taint("SetFMUstate(corrupted state)", "SetFMUstate(corrupted %s)", how);
            }
            if (st2 == fmi2OK) {
                s->phase = PH_RUN;
                if (chance(0.8))
                    check_values(s, "after restoring a deserialised state");
                if (!s->me && chance(0.7))
                    do_step(s);
            } else if (chance(0.7)) {
                /* an error leaves the instance usable for the calls the standard allows */
                enter("fmi2GetFMUstate(slot %d) after a refused restore", (k + 1) % N_SLOTS);
                F.GetFMUstate(s->c, &s->slot[(k + 1) % N_SLOTS]);
                enter("fmi2DoStep after a refused restore");
                if (!s->me)
                    F.DoStep(s->c, s->t, 0.1, fmi2True);
                else
                    F.EnterEventMode(s->c);
            }
        }
        break;
    }
    }
}

static void other_call(seq *s)
{
    fmi2Status st;
    switch (below(12)) {
    case 0: {
        const double tols[] = {1e-6, 0.0, -1.0, NAN, 2.0, 1e-300};
        const double starts[] = {0.0, 0.0, 5.0, -1.0, NAN, INFINITY, 1e300, -1e300};
        const double tol = tols[below(6)], t0 = starts[below(8)];
        enter("fmi2SetupExperiment(tol %g, start %g)", tol, t0);
        st = F.SetupExperiment(s->c, fmi2True, tol, t0, chance(0.5), t0 + 100.0);
        if (st == fmi2OK) {
            s->t = t0;
            if (!isfinite(t0)) {
                find("ok-refused", "fmi2SetupExperiment with a non-finite start time returns "
                     "fmi2OK", "start %g", t0);
                taint("SetupExperiment(non-finite start)", "SetupExperiment(start = %g)", t0);
            }
        }
        break;
    }
    case 1:
        enter("fmi2EnterInitializationMode");
        if (F.EnterInitializationMode(s->c) == fmi2OK)
            s->phase = PH_INIT;
        break;
    case 2:
        enter("fmi2ExitInitializationMode");
        if (F.ExitInitializationMode(s->c) == fmi2OK)
            s->phase = PH_RUN;
        break;
    case 3:
        enter("fmi2Reset");
        if (F.Reset(s->c) == fmi2OK) {
            s->phase = PH_INST;
            s->t = 0.0;
            taint("clean", "%s", "");
        }
        break;
    case 4:
        enter("fmi2Terminate");
        if (F.Terminate(s->c) == fmi2OK)
            s->phase = PH_TERM;
        break;
    case 5: {
        static fmi2Integer iv[MAX_VARS];
        enter("fmi2GetInteger(all %d)", N_INT);
        F.GetInteger(s->c, INT_VRS, (size_t)N_INT, iv);
        break;
    }
    case 6: {
        fmi2Real r = 0;
        fmi2Status sv;
        enter("fmi2GetRealStatus / GetStatus / CancelStep");
        F.GetRealStatus(s->c, fmi2LastSuccessfulTime, &r);
        F.GetStatus(s->c, fmi2DoStepStatus, &sv);
        F.CancelStep(s->c);
        break;
    }
    case 7: {
        fmi2ValueReference a = REAL_VRS[below(N_REAL)], b = REAL_VRS[below(N_REAL)];
        fmi2Real dv = 1.0, out = 0.0;
        fmi2Integer order = 1;
        enter("fmi2GetDirectionalDerivative / SetRealInputDerivatives");
        F.GetDirectionalDerivative(s->c, &a, 1, &b, 1, &dv, &out);
        F.SetRealInputDerivatives(s->c, &a, 1, &order, &dv);
        break;
    }
    case 8: {
        fmi2String cats[] = {"logStatusError", "bogus", NULL};
        enter("fmi2SetDebugLogging");
        F.SetDebugLogging(s->c, (fmi2Boolean)below(2), (size_t)below(3), cats);
        break;
    }
    case 9: {
        fmi2EventInfo info;
        memset(&info, 0, sizeof info);
        enter("fmi2EnterEventMode / NewDiscreteStates / EnterContinuousTimeMode");
        F.EnterEventMode(s->c);
        F.NewDiscreteStates(s->c, &info);
        F.EnterContinuousTimeMode(s->c);
        break;
    }
    case 10: {
        static double x[64];
        enter("fmi2GetNominalsOfContinuousStates / GetContinuousStates (wrong counts)");
        F.GetNominalsOfContinuousStates(s->c, x, (size_t)below(N_STATES + 2));
        F.GetContinuousStates(s->c, x, (size_t)below(N_STATES + 2));
        break;
    }
    default: {
        fmi2Boolean bv = 0;
        fmi2ValueReference vr = 1;
        enter("fmi2GetBoolean / SetBoolean");
        F.GetBoolean(s->c, &vr, 1, &bv);
        F.SetBoolean(s->c, &vr, 1, &bv);
        break;
    }
    }
}

static void lifecycle(seq *s)
{
    /* the next call a well-behaved importer would make */
    switch (s->phase) {
    case PH_INST:
        if (chance(0.4)) {
            enter("fmi2SetupExperiment(tol 1e-6, start 0)");
            F.SetupExperiment(s->c, fmi2True, 1e-6, 0.0, fmi2False, 0.0);
            s->t = 0.0;
        }
        enter("fmi2EnterInitializationMode");
        if (F.EnterInitializationMode(s->c) == fmi2OK)
            s->phase = PH_INIT;
        break;
    case PH_INIT:
        if (chance(0.3))
            check_values(s, "in initialisation mode");
        enter("fmi2ExitInitializationMode");
        if (F.ExitInitializationMode(s->c) == fmi2OK) {
            s->phase = PH_RUN;
            if (s->me) {
                fmi2EventInfo info;
                memset(&info, 0, sizeof info);
                enter("fmi2NewDiscreteStates / EnterContinuousTimeMode");
                F.NewDiscreteStates(s->c, &info);
                F.EnterContinuousTimeMode(s->c);
            }
        }
        break;
    case PH_RUN:
        if (s->me)
            me_step(s);
        else
            do_step(s);
        break;
    default:
        enter("fmi2Reset");
        if (F.Reset(s->c) == fmi2OK) {
            s->phase = PH_INST;
            s->t = 0.0;
            taint("clean", "%s", "");
        }
    }
}

static int run_sequence(long seed)
{
    rs = (uint64_t)seed * 0x2545f4914f6cdd1dull + 12345u;
    taint("clean", "%s", "");
    seq s;
    memset(&s, 0, sizeof s);
    s.me = (int)(seed & 1);
    const char *guid = getenv("FMU_GUID");
    const char *name = "fuzz";
    if (chance(0.02))
        guid = chance(0.5) ? "{00000000-0000-0000-0000-000000000000}" : NULL;
    if (chance(0.02))
        name = NULL;
    enter("fmi2Instantiate(%s, %s)", s.me ? "ME" : "CS", guid ? "GUID" : "NULL GUID");
    s.c = F.Instantiate(name, s.me ? fmi2ModelExchange : fmi2CoSimulation, guid, "file:///tmp",
                        &CALLBACKS, fmi2False, (fmi2Boolean)chance(0.3));
    if (!s.c)
        return 0;
    s.phase = PH_INST;
    const int n = 6 + below(30);
    const double wrong_phase = chance(0.3) ? 0.3 : 0.05;
    for (int i = 0; i < n; i++) {
        const double r = unit();
        if (r < 0.35)
            lifecycle(&s);
        else if (r < 0.55)
            set_real(&s);
        else if (r < 0.75)
            state_op(&s);
        else if (r < 0.75 + wrong_phase)
            other_call(&s);
        else
            check_values(&s, "between calls");
    }
    if (chance(0.8)) {
        enter("fmi2Terminate");
        F.Terminate(s.c);
    }
    if (chance(0.1)) {
        enter("fmi2Reset before free");
        F.Reset(s.c);
    }
    for (int k = 0; k < N_SLOTS; k++) {
        enter("fmi2FreeFMUstate(slot %d) twice", k);
        F.FreeFMUstate(s.c, &s.slot[k]);
        F.FreeFMUstate(s.c, &s.slot[k]); /* the pointer is NULL now: allowed */
        free(s.ser[k]);
    }
    enter("fmi2FreeInstance");
    F.FreeInstance(s.c);
    F.FreeInstance(NULL);
    return 0;
}

/* ---- the parent ------------------------------------------------------------------ */

#define MAX_HANG_CLASSES 64
static char HUNG[MAX_HANG_CLASSES][160];
static int HUNG_N[MAX_HANG_CLASSES], N_HUNG;

/* The class of a call for hang counting: its text up to the first digit of a value. */
static void call_class(const char *call, char *out, size_t n)
{
    snprintf(out, n, "%s", call);
    char *p = strchr(out, '(');
    char *h = strstr(out, "[h ");
    if (h && p) { /* fmi2DoStep(..) [h inf] -> fmi2DoStep [h inf] */
        memmove(p, h - 1, strlen(h - 1) + 1);
    } else if (p) {
        *p = '\0';
    }
}

static int *hang_count(const char *cls, int add)
{
    for (int i = 0; i < N_HUNG; i++)
        if (!strcmp(HUNG[i], cls)) {
            HUNG_N[i] += add;
            return &HUNG_N[i];
        }
    if (N_HUNG < MAX_HANG_CLASSES && add) {
        snprintf(HUNG[N_HUNG], sizeof HUNG[0], "%s", cls);
        HUNG_N[N_HUNG] = add;
        return &HUNG_N[N_HUNG++];
    }
    return NULL;
}

/* Wait for the child, killing it when it stays in one call too long. Returns
 * "exit" (status in *status) or "hang". SIGCHLD is blocked, so sigtimedwait wakes at
 * the child's exit at once. */
static const char *watch(pid_t pid, int *status, char *cls, size_t ncls)
{
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGCHLD);
    for (;;) {
        if (waitpid(pid, status, WNOHANG) == pid)
            return "exit";
        call_class(P->call, cls, ncls);
        const int *seen = hang_count(cls, 0);
        const int normal = strstr(cls, "[h finite]") != NULL;
        const double limit = seen && *seen >= 2 && !normal ? FAST_TIMEOUT : CALL_TIMEOUT;
        const double left = P->since + limit - now();
        if (left <= 0) {
            kill(pid, SIGKILL);
            waitpid(pid, status, 0);
            hang_count(cls, 1);
            return "hang";
        }
        const double wait = left < 0.02 ? left : 0.02;
        struct timespec ts = {0, (long)(wait * 1e9)};
        sigtimedwait(&set, NULL, &ts);
    }
}

static void report(long seed, const char *outcome, int status)
{
    char detail[400] = "";
    if (!strcmp(outcome, "crash"))
        snprintf(detail, sizeof detail, "%s in %s",
                 WIFSIGNALED(status) ? strsignal(WTERMSIG(status)) : "exit status", P->call);
    else if (!strcmp(outcome, "hang"))
        snprintf(detail, sizeof detail, "no return from %s", P->call);
    printf("SEQ\t%ld\t%s\t%d\t%s\t%s\t%s\t%s\n", seed, outcome, P->calls, detail,
           P->taint[0] ? P->taint : "clean", P->taint_detail, P->state_op);
}

/* Run seeds [from, to) in one child, printing "SEQ .. ok" after each; returns the seed
 * the child was in when it crashed or hung (outcome in *outcome), or `to`. */
static long batch(long from, long to, const char **outcome, int *status)
{
    fflush(stdout);
    memset(P, 0, sizeof *P);
    P->since = now();
    const pid_t pid = fork();
    if (pid < 0)
        exit(3);
    if (pid == 0) {
        struct rlimit lim = {1u << 30, 1u << 30};
        setrlimit(RLIMIT_AS, &lim);
        for (long seed = from; seed < to; seed++) {
            P->seed = seed;
            P->calls = 0;
            P->taint[0] = P->taint_detail[0] = P->state_op[0] = '\0';
            SEED = seed;
            if (TRACE)
                fprintf(stderr, "sequence %ld (%s)\n", seed, (seed & 1) ? "ME" : "CS");
            run_sequence(seed);
            report(seed, "ok", 0);
            fflush(stdout);
        }
        _exit(0);
    }
    char cls[160] = "";
    const char *how = watch(pid, status, cls, sizeof cls);
    if (!strcmp(how, "hang")) {
        *outcome = "hang";
        return P->seed;
    }
    if (WIFSIGNALED(*status) || WEXITSTATUS(*status)) {
        *outcome = "crash";
        return P->seed;
    }
    *outcome = "ok";
    return to;
}

int main(int argc, char **argv)
{
    if (argc < 6) {
        fprintf(stderr, "usage: fmu_fuzz SO VARS GUID FIRST COUNT [--trace] [--batch N]\n");
        return 3;
    }
    load(argv[1]);
    read_vars(argv[2]);
    setenv("FMU_GUID", argv[3], 1);
    const long first = atol(argv[4]), count = atol(argv[5]);
    long size = 25;
    for (int i = 6; i < argc; i++) {
        if (!strcmp(argv[i], "--trace"))
            TRACE = 1;
        else if (!strcmp(argv[i], "--batch") && i + 1 < argc)
            size = atol(argv[++i]);
    }
    if (size < 1)
        size = 1;
    P = mmap(NULL, sizeof *P, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
    if (P == MAP_FAILED)
        return 3;
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGCHLD);
    sigprocmask(SIG_BLOCK, &set, NULL);
    setvbuf(stdout, NULL, _IOLBF, 0);
    long seed = first;
    const long end = first + count;
    while (seed < end) {
        const long to = seed + size < end ? seed + size : end;
        const char *outcome = "ok";
        int status = 0;
        const long at = batch(seed, to, &outcome, &status);
        if (!strcmp(outcome, "ok")) {
            seed = to;
            continue;
        }
        if (!strcmp(outcome, "crash") && size > 1) {
            /* again alone, to tell a crash of this sequence from one the earlier
             * sequences of the batch prepared */
            const char *alone = "ok";
            int st2 = 0;
            batch(at, at + 1, &alone, &st2);
            if (!strcmp(alone, "ok")) {
                printf("SEQ\t%ld\tcrash-in-batch\t0\t%s after seeds %ld..%ld in one process"
                       "\tclean\t\t\n", at,
                       WIFSIGNALED(status) ? strsignal(WTERMSIG(status)) : "exit status",
                       seed, at - 1);
            } else {
                report(at, alone, st2);
            }
        } else {
            report(at, outcome, status);
        }
        seed = at + 1;
    }
    return 0;
}

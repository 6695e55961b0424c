/*
 * fmu_calls: a fixed sequence of FMI 2.0 Co-Simulation calls, for the regression tests
 * of single hostile calls (fmi2DoStep(0, inf), an input of 1e20, ...).
 *
 *   fmu_calls SO VARS GUID CALL...
 *
 * CALL is one of: init (instantiate, set up at t = 0, enter and exit initialisation),
 * set NAME VALUE, step T H, get NAME, free. Each call prints one line:
 *   <call> -> <status> [<value>]
 * and the log messages of the FMU are printed as "log: ...".
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    (void)name;
    (void)category;
    char buf[1024];
    va_list ap;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message, ap);
    va_end(ap);
    printf("log: [%d] %s\n", (int)status, buf);
    fflush(stdout);
}

static unsigned vr_of(const char *vars, const char *name)
{
    FILE *f = fopen(vars, "r");
    unsigned vr;
    char type[4], caus[16], var[16], nm[96];
    double start;
    while (f && fscanf(f, "%u %3s %15s %15s %lf %95s", &vr, type, caus, var, &start, nm) == 6)
        if (!strcmp(nm, name)) {
            fclose(f);
            return vr;
        }
    if (f)
        fclose(f);
    fprintf(stderr, "fmu_calls: no variable %s\n", name);
    exit(3);
}

int main(int argc, char **argv)
{
    if (argc < 4)
        return 3;
    void *so = dlopen(argv[1], RTLD_NOW);
    if (!so)
        return 3;
#define S(n) fmi2##n##TYPE *n = (fmi2##n##TYPE *)dlsym(so, "fmi2" #n)
    S(Instantiate); S(SetupExperiment); S(EnterInitializationMode); S(ExitInitializationMode);
    S(SetReal); S(GetReal); S(DoStep); S(Terminate); S(FreeInstance);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = NULL;
    setvbuf(stdout, NULL, _IOLBF, 0);
    for (int i = 4; i < argc; i++) {
        fmi2Status st = fmi2OK;
        if (!strcmp(argv[i], "init")) {
            c = Instantiate("calls", fmi2CoSimulation, argv[3], "", &cb, fmi2False, fmi2False);
            if (!c) {
                printf("init -> no instance\n");
                return 1;
            }
            st = SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
            st = st ? st : EnterInitializationMode(c);
            st = st ? st : ExitInitializationMode(c);
            printf("init -> %d\n", (int)st);
        } else if (!strcmp(argv[i], "set") && i + 2 < argc) {
            const fmi2ValueReference vr = vr_of(argv[2], argv[i + 1]);
            const double x = strtod(argv[i + 2], NULL);
            st = SetReal(c, &vr, 1, &x);
            printf("set %s %g -> %d\n", argv[i + 1], x, (int)st);
            i += 2;
        } else if (!strcmp(argv[i], "step") && i + 2 < argc) {
            const double t = strtod(argv[i + 1], NULL), h = strtod(argv[i + 2], NULL);
            printf("step %g %g ...\n", t, h);
            st = DoStep(c, t, h, fmi2True);
            printf("step %g %g -> %d\n", t, h, (int)st);
            i += 2;
        } else if (!strcmp(argv[i], "get") && i + 1 < argc) {
            const fmi2ValueReference vr = vr_of(argv[2], argv[i + 1]);
            double x = NAN;
            st = GetReal(c, &vr, 1, &x);
            printf("get %s -> %d %.17g\n", argv[i + 1], (int)st, x);
            i += 1;
        } else if (!strcmp(argv[i], "free")) {
            Terminate(c);
            FreeInstance(c);
            c = NULL;
            printf("free -> 0\n");
        } else {
            fprintf(stderr, "fmu_calls: bad call %s\n", argv[i]);
            return 3;
        }
    }
    return 0;
}

/*
 * The FMI 2.0 adapter's instance and the helpers its files share:
 *
 *   fmi2_cstsim.c   instances, set-up, initialisation, logging, the helpers
 *   fmi2_values.c   getting and setting variables by value reference
 *   fmi2_state.c    FMU state: get, set, free, serialise
 *   fmi2_steps.c    Co-Simulation steps and Model Exchange calls
 *
 * Nothing here is a second model: every call goes to cstsim.h.
 */
#ifndef FMI2_CSTSIM_H
#define FMI2_CSTSIM_H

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

/* set while an instance lives: a call on a freed one is refused (where the
 * memory has not been reused) rather than followed */
#define FMU_MAGIC 0x43535446u /* "CSTF" */

typedef struct component {
    unsigned magic;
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

/* The most solver steps one fmi2DoStep may take: a whole 300 s start of the
 * thesis model takes 255, so no real communication step comes near it, and a
 * step that would need more is refused (at once, when the HTC delay's largest
 * step already tells) within a fraction of a second. */
#define CST_FMU_STEP_BUDGET 1e4

#define ANY_PHASE 0x7fu
#define P_(x) (1u << (x))

/* Log through the importer's logger (messages of status OK only with logging on). */
void fmu_log(component *c, fmi2Status status, const char *category, const char *fmt, ...);
/* Log an error with one string argument; the instance goes on. */
fmi2Status fmu_fail(component *c, const char *fmt, const char *detail);
/* Log the core's last error after `what`; the instance is in error. */
fmi2Status fmu_core_error(component *c, const char *what);
/* Whether fn may be called in the instance's phase (one bit per phase); logs why not. */
int fmu_allowed(component *c, const char *fn, unsigned phases);
/* The variable of value reference vr, if it has the type asked for; logs why not. */
const cst_fmu_var *fmu_variable(component *c, const char *fn, fmi2ValueReference vr,
                                int integer);
/* fmi2OK if the n values are finite, else fmi2Error with the first one logged
 * ("what" names the kind of value): no NaN or inf is handed out with fmi2OK. */
fmi2Status fmu_finite_values(component *c, const char *fn, const char *what, const double *v,
                             size_t n);
/* After a step: fmi2OK if the outputs are finite, else the instance is in
 * error (the model has left the range where it means anything). */
fmi2Status fmu_check_finite(component *c, const char *fn);
/* Initialise the model from the current set-up, if it changed. */
fmi2Status fmu_prepare_run(component *c);
/* Warn once when the HTC table has been read at its grid's edge. */
void fmu_check_table_edge(component *c);

#endif

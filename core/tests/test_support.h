/*
 * Shared by the C test programs of the core (test_core.c, test_api.c): see
 * test_support.c.
 */
#ifndef CST_TEST_SUPPORT_H
#define CST_TEST_SUPPORT_H

#include "cstsim.h"

#define RPM (2.0 * CST_PI / 60.0) /* rad/s per rpm */
#define NOUT CST_NUM_OUTPUTS

/* ---- reporting */
/* One check: prints "ok - ..." or "not ok - ..."; returns ok. */
int check(int ok, const char *fmt, ...);
/* A diagnostic line, "# ...". */
void note(const char *fmt, ...);
/* A bug in the test itself: report and abort. */
void die(const char *fmt, ...);
int contains(const char *s, const char *part);
void *xmalloc(size_t size);
/* Prints the final "# N checks, M failed"; the exit status of the program. */
int test_summary(void);

/* ---- configurations */
/* Set a parameter by its dotted name; an unknown name is a bug in the test. */
void set(cst_model *m, const char *name, double value);
void set_signal(cst_model *m, int sig, int n, const double *t, const double *v);

enum { CST_START, GEAR_RAMP, THERMAL_STEP, N_SCENARIOS };

typedef struct scenario {
    const char *name;
    double t_end, dt_out;
    int gearbox;
} scenario;

extern const scenario SCENARIOS[N_SCENARIOS];

/* Set up a scenario on a fresh model (not initialised).  clutch_torque > 0
 * replaces the prescribed 130 N*m of thermal-step. */
cst_model *make_scenario(int which, double clutch_torque);
int rows_needed(const scenario *s);

/* A complete run of one scenario: rows, summary, events. */
typedef struct result {
    int rc;
    char err[512];
    double *rows;
    int n_rows;
    cst_summary summary;
    int n_events;
    double ev_t[64];
    int ev_k[64];
} result;

void run_model(cst_model *m, const scenario *s, result *r);
void run_scenario(int which, result *r);
/* bit-for-bit equality of two runs (rows, summary and event log) */
int same_result(const result *a, const result *b);
double max3(double a, double b, double c);

/* ---- test_api.c: the tables, derived quantities and error paths */
void test_api_tables(void);
void test_enum_words(void);
void test_motor_curve(void);
void test_tunable(void);
void test_derived(void);
void test_not_initialized(void);
void test_rows(void);
void test_run_pieces(const result *solo);
void test_stop_request(void);
void test_invalid_param(const char *name, double value, const char *key, const char *what);
void test_several_faults(void);
void test_signals(const result *solo);
void test_nonfinite(void);

#endif

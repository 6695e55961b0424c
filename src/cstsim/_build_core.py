"""cffi build script for the cstsim C core (API mode, run by ``pip install``)."""

from pathlib import Path

from cffi import FFI

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "core"
SOURCES = sorted(str(p.relative_to(ROOT)) for p in (CORE / "src").glob("*.c"))

CDEF = """
typedef struct cst_model cst_model;
typedef struct cst_stats {
    long steps; long rejected; long rhs_evals; long jac_evals; long lu_decomps;
    long events; long time_events; double wall_time;
} cst_stats;
typedef struct cst_summary {
    double peak_disc_temperature; double time_of_peak; double lockup_time;
    double breakaway_time; double clutch_heat; double cooling_heat; double stored_heat;
    double input_work; double load_work; double kinetic_energy_start;
    double kinetic_energy_end; double t_start; double t_end;
} cst_summary;

static const int CST_NEED_GEAR, CST_NEED_CLUTCH, CST_NEED_FRICTION, CST_NEED_THERMAL,
    CST_NEED_PRESSURE, CST_NEED_PRESSURE_PI, CST_NEED_TORQUE_PI, CST_NEED_RING_PI,
    CST_NEED_MOTOR_PI, CST_NEED_CONVEYOR, CST_NEED_TANH, CST_NEED_OIL;
static const int CST_LOCKUP_SWITCH, CST_LOCKUP_STICK_SLIP;
static const int CST_KIN_GEARBOX, CST_KIN_PRESCRIBED_SLIP;
static const int CST_CTRL_PRESCRIBED_TORQUE, CST_CTRL_PRESCRIBED_FORCE, CST_CTRL_TORQUE_PI,
    CST_CTRL_PRESSURE_PI, CST_CTRL_PRESSURE_COMMAND;
static const int CST_MOTOR_SPEED_SOURCE, CST_MOTOR_PI;
static const int CST_LOAD_TORQUE, CST_LOAD_CONVEYOR;
static const int CST_HTC_MAP_RAW, CST_HTC_MAP_EQUIVALENT;
static const int CST_INTERP_LINEAR, CST_INTERP_PREVIOUS;
static const int CST_CHECK_ANY, CST_CHECK_POSITIVE, CST_CHECK_NONNEGATIVE, CST_CHECK_COUNT;
static const int CST_NUM_PARAMS, CST_NUM_SIGNALS, CST_NUM_OUTPUTS;
static const int CST_E_PARAM, CST_E_STATE, CST_E_SOLVER, CST_E_NONFINITE, CST_E_MEMORY,
    CST_E_RANGE;
static const int CST_EV_LOCKUP, CST_EV_BREAKAWAY, CST_EV_CARRIER_START, CST_EV_CARRIER_STOP,
    CST_EV_SATURATION, CST_EV_DESATURATION, CST_EV_ENGAGE, CST_EV_DISENGAGE,
    CST_EV_HTC_RISE, CST_EV_HTC_FALL, CST_EV_TIME, CST_EV_CARRIER_BACK;

cst_model *cst_create(void);
void cst_free(cst_model *m);
cst_model *cst_clone_setup(const cst_model *m);
int cst_param_count(void);
const char *cst_param_name(int id);
const char *cst_param_unit(int id);
const char *cst_param_description(int id);
double cst_param_default(int id);
int cst_param_needed_by(int id);
int cst_param_check(int id);
int cst_param_index(const char *name);
int cst_signal_count(void);
const char *cst_signal_name(int id);
const char *cst_signal_unit(int id);
int cst_output_count(void);
const char *cst_output_name(int id);
const char *cst_output_unit(int id);
const char *cst_output_description(int id);
int cst_set_param(cst_model *m, int id, double value);
double cst_get_param(const cst_model *m, int id);
int cst_set_htc_table(cst_model *m, int n_force, const double *force, int n_speed,
                      const double *speed, const double *values);
int cst_set_signal(cst_model *m, int signal, int n, const double *t, const double *v,
                   int interpolation);
int cst_set_solver(cst_model *m, double rtol, double max_step, double fixed_step);
int cst_features(const cst_model *m);
int cst_validate(const cst_model *m, int flags, char *buf, int size);
#define CST_VALIDATE_VALUES_ONLY 1
int cst_initialize(cst_model *m, double t0);
int cst_run(cst_model *m, double t_end, double dt_out, double *rows, int max_rows,
            int *n_rows);
int cst_advance(cst_model *m, double t_target);
int cst_state_count(const cst_model *m);
int cst_get_state(const cst_model *m, double *y);
int cst_eval_derivatives(cst_model *m, double t, const double *y, double *dydt);
int cst_get_outputs(const cst_model *m, double *out);
double cst_get_time(const cst_model *m);
int cst_get_stats(const cst_model *m, cst_stats *stats);
int cst_get_summary(const cst_model *m, cst_summary *summary);
int cst_event_count(const cst_model *m);
int cst_event_get(const cst_model *m, int i, double *time, int *kind);
const char *cst_last_error(const cst_model *m);
int cst_batch_count(void);
const char *cst_batch_name(int id);
const char *cst_batch_unit(int id);
int cst_batch_run(const cst_model *tmpl, double t0, double t_end, int n_runs, int n_vary,
                  const int *param_ids, const double *values, double *results, int *status,
                  char *errors, int err_stride, int n_series, const int *series_ids,
                  int n_samples, double *series, volatile long *progress);
int cst_replay_kinematics(const cst_model *m, int n, const double *motor_speed,
                          const double *output_speed, double *omega_sun, double *omega_carrier,
                          double *omega_ring);
int cst_replay_torques(const cst_model *m, int n, const double *input_power,
                       const double *motor_speed, const double *bias, const double *ring_accel,
                       double *tau_in, double *tau_clutch, double *tau_load);
double cst_replay_viscous_input_torque(const cst_model *m);
int cst_gearbox_accelerations(const double J[3], double r_sun, double r_ring,
                              const double tau[3], double out[4]);
double cst_effective_radius(double outer_radius, double inner_radius);
double cst_viscous_drag_from_oil(double friction_surfaces, double kinematic_viscosity,
                                 double oil_density, double outer_radius,
                                 double inner_radius, double plate_clearance);
"""

ffibuilder = FFI()
ffibuilder.cdef(CDEF)
ffibuilder.set_source(
    "cstsim._core",
    '#include "cstsim.h"',
    sources=SOURCES,
    include_dirs=[str(CORE / "include")],
    extra_compile_args=["-std=c11", "-O2", "-Wall", "-Wextra"],
    libraries=["m"],
)

if __name__ == "__main__":
    ffibuilder.compile(verbose=True)

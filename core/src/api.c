/*
 * Public API of the cstsim core: the parameter, signal and output tables,
 * model lifetime, setup and running.  See cstsim.h.
 */
#include "internal.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct param_info {
    const char *name, *unit, *desc;
    double def;
    int need, check;
} param_info;

static const param_info PARAMS[CST_NUM_PARAMS] = {
#define CST_PARAM(id, name, unit, def, need, check, desc) {name, unit, desc, def, need, check},
#include "cstsim_params.def"
#undef CST_PARAM
};

typedef struct channel_info {
    const char *name, *unit, *desc;
} channel_info;

static const channel_info SIGNALS[CST_NUM_SIGNALS] = {
#define CST_SIGNAL(id, name, unit, desc) {name, unit, desc},
#include "cstsim_signals.def"
#undef CST_SIGNAL
};

static const channel_info OUTPUTS[CST_NUM_OUTPUTS] = {
#define CST_OUTPUT(id, name, unit, desc) {name, unit, desc},
#include "cstsim_outputs.def"
#undef CST_OUTPUT
};

int cst_param_count(void) { return CST_NUM_PARAMS; }
int cst_signal_count(void) { return CST_NUM_SIGNALS; }
int cst_output_count(void) { return CST_NUM_OUTPUTS; }

#define IN_RANGE(i, n) ((i) >= 0 && (i) < (n))

const char *cst_param_name(int id) { return IN_RANGE(id, CST_NUM_PARAMS) ? PARAMS[id].name : NULL; }
const char *cst_param_unit(int id) { return IN_RANGE(id, CST_NUM_PARAMS) ? PARAMS[id].unit : NULL; }
const char *cst_param_description(int id)
{
    return IN_RANGE(id, CST_NUM_PARAMS) ? PARAMS[id].desc : NULL;
}
double cst_param_default(int id) { return IN_RANGE(id, CST_NUM_PARAMS) ? PARAMS[id].def : NAN; }
int cst_param_needed_by(int id) { return IN_RANGE(id, CST_NUM_PARAMS) ? PARAMS[id].need : 0; }
int cst_param_check(int id) { return IN_RANGE(id, CST_NUM_PARAMS) ? PARAMS[id].check : 0; }

int cst_param_index(const char *name)
{
    if (!name)
        return -1;
    for (int i = 0; i < CST_NUM_PARAMS; i++)
        if (strcmp(PARAMS[i].name, name) == 0)
            return i;
    return -1;
}

const char *cst_signal_name(int id) { return IN_RANGE(id, CST_NUM_SIGNALS) ? SIGNALS[id].name : NULL; }
const char *cst_signal_unit(int id) { return IN_RANGE(id, CST_NUM_SIGNALS) ? SIGNALS[id].unit : NULL; }
const char *cst_output_name(int id) { return IN_RANGE(id, CST_NUM_OUTPUTS) ? OUTPUTS[id].name : NULL; }
const char *cst_output_unit(int id) { return IN_RANGE(id, CST_NUM_OUTPUTS) ? OUTPUTS[id].unit : NULL; }
const char *cst_output_description(int id)
{
    return IN_RANGE(id, CST_NUM_OUTPUTS) ? OUTPUTS[id].desc : NULL;
}

/* ---- lifetime ------------------------------------------------------------ */

cst_model *cst_create(void)
{
    cst_model *m = calloc(1, sizeof *m);
    if (!m)
        return NULL;
    for (int i = 0; i < CST_NUM_PARAMS; i++)
        m->p[i] = PARAMS[i].def;
    m->rtol = 1e-6;
    return m;
}

static void free_htc(htc_table *h);

static void free_setup(cst_model *m)
{
    free_htc(&m->htc);
    for (int s = 0; s < CST_NUM_SIGNALS; s++) {
        free(m->sig[s].t);
        free(m->sig[s].v);
        memset(&m->sig[s], 0, sizeof m->sig[s]);
    }
}

void cst_free(cst_model *m)
{
    if (!m)
        return;
    free_setup(m);
    free(m->bp);
    free(m->hist.t);
    free(m->hist.v);
    free(m->scratch);
    ros_destroy(m->w);
    free(m);
}

static double *dup(const double *src, int n)
{
    double *d = malloc((size_t)(n > 0 ? n : 1) * sizeof(double));
    if (d && n > 0)
        memcpy(d, src, (size_t)n * sizeof(double));
    return d;
}

cst_model *cst_clone_setup(const cst_model *src)
{
    cst_model *m = cst_create();
    if (!m)
        return NULL;
    memcpy(m->p, src->p, sizeof m->p);
    m->rtol = src->rtol;
    m->max_step = src->max_step;
    m->fixed_step = src->fixed_step;
    if (src->htc.nf > 0 &&
        cst_set_htc_table(m, src->htc.nf, src->htc.force, src->htc.nn, src->htc.speed,
                          src->htc.values) != 0) {
        cst_free(m);
        return NULL;
    }
    for (int s = 0; s < CST_NUM_SIGNALS; s++) {
        const cst_signal *from = &src->sig[s];
        if (from->n == 0)
            continue;
        /* copied as is: an input (cst_set_input) has a time of -inf that
         * cst_set_signal would refuse */
        cst_signal *to = &m->sig[s];
        to->t = dup(from->t, from->n);
        to->v = dup(from->v, from->n);
        if (!to->t || !to->v) {
            cst_free(m);
            return NULL;
        }
        to->n = from->n;
        to->interp = from->interp;
    }
    return m;
}

/* ---- setup ---------------------------------------------------------------- */

int cst_set_param(cst_model *m, int id, double value)
{
    if (!IN_RANGE(id, CST_NUM_PARAMS))
        return set_error(m, CST_E_RANGE, "unknown parameter id %d", id);
    m->p[id] = value;
    m->initialized = 0;
    return 0;
}

double cst_get_param(const cst_model *m, int id)
{
    return IN_RANGE(id, CST_NUM_PARAMS) ? m->p[id] : NAN;
}

static int increasing(const double *x, int n)
{
    for (int i = 0; i < n; i++)
        if (!isfinite(x[i]) || (i > 0 && !(x[i] > x[i - 1])))
            return 0;
    return 1;
}

static void free_htc(htc_table *h)
{
    free(h->force);
    free(h->speed);
    free(h->values);
    memset(h, 0, sizeof *h);
}

/* A refused table leaves the previous one in place. */
int cst_set_htc_table(cst_model *m, int n_force, const double *force, int n_speed,
                      const double *speed, const double *values)
{
    if (n_force == 0) {
        free_htc(&m->htc);
        m->initialized = 0;
        return 0;
    }
    if (n_force < 1 || n_speed < 1)
        return set_error(m, CST_E_PARAM, "HTC table needs at least one force and one speed");
    if (!increasing(force, n_force) || !increasing(speed, n_speed))
        return set_error(m, CST_E_PARAM,
                         "HTC table axes must be finite and strictly increasing");
    for (int i = 0; i < n_force * n_speed; i++)
        if (!isfinite(values[i]) || values[i] < 0.0)
            return set_error(m, CST_E_PARAM,
                             "HTC table value %d is %g; values must be finite and >= 0", i,
                             values[i]);
    htc_table t = {n_force, n_speed, dup(force, n_force), dup(speed, n_speed),
                   dup(values, n_force * n_speed)};
    if (!t.force || !t.speed || !t.values) {
        free_htc(&t);
        return set_error(m, CST_E_MEMORY, "out of memory");
    }
    free_htc(&m->htc);
    m->htc = t;
    m->initialized = 0;
    return 0;
}

int cst_set_signal(cst_model *m, int signal, int n, const double *t, const double *v,
                   int interpolation)
{
    if (!IN_RANGE(signal, CST_NUM_SIGNALS))
        return set_error(m, CST_E_RANGE, "unknown signal id %d", signal);
    cst_signal *s = &m->sig[signal];
    if (n == 0) {
        free(s->t);
        free(s->v);
        memset(s, 0, sizeof *s);
        m->initialized = 0;
        return 0;
    }
    if (n < 0)
        return set_error(m, CST_E_PARAM, "signal %s: negative length", SIGNALS[signal].name);
    if (interpolation != CST_INTERP_LINEAR && interpolation != CST_INTERP_PREVIOUS)
        return set_error(m, CST_E_PARAM, "signal %s: unknown interpolation %d",
                         SIGNALS[signal].name, interpolation);
    for (int i = 0; i < n; i++) {
        if (!isfinite(t[i]) || !isfinite(v[i]))
            return set_error(m, CST_E_PARAM, "signal %s: point %d is not finite (t = %g, v = %g)",
                             SIGNALS[signal].name, i, t[i], v[i]);
        if (i > 0 && t[i] < t[i - 1])
            return set_error(m, CST_E_PARAM,
                             "signal %s: time goes backwards at point %d (%g after %g)",
                             SIGNALS[signal].name, i, t[i], t[i - 1]);
        if (i > 1 && t[i] == t[i - 1] && t[i - 1] == t[i - 2])
            return set_error(m, CST_E_PARAM, "signal %s: time %g appears more than twice",
                             SIGNALS[signal].name, t[i]);
    }
    double *tt = dup(t, n), *vv = dup(v, n);
    if (!tt || !vv) {
        free(tt);
        free(vv);
        return set_error(m, CST_E_MEMORY, "out of memory");
    }
    free(s->t);
    free(s->v);
    s->t = tt;
    s->v = vv;
    s->n = n;
    s->interp = interpolation;
    m->initialized = 0;
    return 0;
}

int cst_set_solver(cst_model *m, double rtol, double max_step, double fixed_step)
{
    if (!(rtol > 0.0 && rtol < 1.0))
        return set_error(m, CST_E_PARAM, "rtol must be in (0, 1), got %g", rtol);
    if (!(max_step >= 0.0) || !(fixed_step >= 0.0))
        return set_error(m, CST_E_PARAM, "max_step and fixed_step must be >= 0");
    m->rtol = rtol;
    m->max_step = max_step;
    m->fixed_step = fixed_step;
    m->initialized = 0;
    return 0;
}

int cst_initialize(cst_model *m, double t0)
{
    if (!isfinite(t0))
        return set_error(m, CST_E_PARAM, "start time must be finite");
    return model_initialize(m, t0);
}

/* ---- running ---------------------------------------------------------------- */

int cst_run(cst_model *m, double t_end, double dt_out, double *rows, int max_rows, int *n_rows)
{
    if (!m->initialized)
        return set_error(m, CST_E_STATE, "cst_run called before cst_initialize");
    const double t = m->w->t;
    if (!(t_end > t))
        return set_error(m, CST_E_PARAM, "end time %g must be after the current time %g", t_end,
                         t);
    if (!(dt_out > 0.0))
        return set_error(m, CST_E_PARAM, "output interval must be > 0, got %g", dt_out);
    const double span = (t_end - t) / dt_out;
    const double need = floor(span + 1e-9) + 2.0;
    if (need > (double)max_rows)
        return set_error(m, CST_E_RANGE, "output buffer holds %d rows, %.0f needed", max_rows,
                         need);
    m->rows = rows;
    m->max_rows = max_rows;
    m->nrows = 0;
    m->out_t0 = t;
    m->out_dt = dt_out;
    m->out_end = t_end;
    model_outputs(m, t, m->w->y, rows);
    m->nrows = 1;
    int rc = model_advance(m, t_end);
    if (rc == 0 && m->nrows < max_rows && output_time(m, m->nrows) >= t_end) {
        model_outputs(m, t_end, m->w->y, rows + (size_t)m->nrows * CST_NUM_OUTPUTS);
        m->nrows++;
    }
    *n_rows = m->nrows;
    m->rows = NULL;
    return rc;
}

int cst_advance(cst_model *m, double t_target)
{
    if (!m->initialized)
        return set_error(m, CST_E_STATE, "cst_advance called before cst_initialize");
    if (!(t_target >= m->w->t))
        return set_error(m, CST_E_PARAM, "cannot advance backwards from %g to %g", m->w->t,
                         t_target);
    return model_advance(m, t_target);
}

int cst_get_outputs(const cst_model *m, double *out)
{
    if (!m->initialized)
        return CST_E_STATE;
    model_outputs((cst_model *)m, m->w->t, m->w->y, out);
    return 0;
}

double cst_get_time(const cst_model *m)
{
    return m->initialized ? m->w->t : NAN;
}

int cst_get_stats(const cst_model *m, cst_stats *stats)
{
    if (!m->w)
        return CST_E_STATE;
    *stats = m->w->stats;
    return 0;
}

int cst_get_summary(const cst_model *m, cst_summary *s)
{
    if (!m->initialized)
        return CST_E_STATE;
    double out[CST_NUM_OUTPUTS];
    model_outputs((cst_model *)m, m->w->t, m->w->y, out);
    s->peak_disc_temperature = m->peak_T;
    s->time_of_peak = m->peak_t;
    s->lockup_time = m->lockup_t;
    s->breakaway_time = m->breakaway_t;
    s->clutch_heat = out[CST_OUT_CLUTCH_HEAT];
    s->cooling_heat = out[CST_OUT_COOLING_HEAT];
    s->stored_heat = m->p[CST_P_SEPARATOR_DISCS] * m->m_cp *
                     (out[CST_OUT_DISC_TEMPERATURE] - m->T0);
    s->input_work = out[CST_OUT_INPUT_WORK];
    s->load_work = out[CST_OUT_LOAD_WORK];
    s->kinetic_energy_start = m->ke0;
    s->kinetic_energy_end = out[CST_OUT_KINETIC_ENERGY];
    s->t_start = m->t0;
    s->t_end = m->w->t;
    return 0;
}

int cst_event_count(const cst_model *m) { return m->nev; }

int cst_event_get(const cst_model *m, int i, double *time, int *kind)
{
    if (!IN_RANGE(i, m->nev))
        return CST_E_RANGE;
    *time = m->ev_t[i];
    *kind = m->ev_k[i];
    return 0;
}

const char *cst_last_error(const cst_model *m)
{
    return m->err;
}

int cst_features(const cst_model *m)
{
    return model_features(m);
}

/* ---- whole-model state ------------------------------------------------------- */
/* Layout: magic, version, the setup (parameters, solver settings, HTC table,
 * signals) and, for an initialised model, the run state (time, step size,
 * state vector, discrete modes, delayed breakpoints, HTC history, bookkeeping).
 * Restoring re-initialises from the setup, which rebuilds every derived value
 * and buffer identically, then overwrites the run state. */

#define STATE_MAGIC 0x53545343u /* "CSTS" */
#define STATE_VERSION 2u
/* the discrete modes and the running summaries, saved and restored field by field */
#define STATE_MODES(X) \
    X(m_ring) X(m_car) X(m_rpi) X(m_mpi) X(m_eng) X(m_lag) X(m_trend) X(m_cell_f) X(m_cell_n)
#define STATE_BOOK(X) X(T0) X(ke0) X(peak_T) X(peak_t) X(lockup_t) X(breakaway_t) X(edge_t)

typedef struct writer {
    unsigned char *p;
    size_t size, used;
} writer;

static void put(writer *w, const void *src, size_t n)
{
    if (n == 0) /* src may then be NULL (an empty table), which memcpy must not see */
        return;
    if (w->p && w->used + n <= w->size)
        memcpy(w->p + w->used, src, n);
    w->used += n;
}

typedef struct reader {
    const unsigned char *p;
    size_t size, used;
    int bad;
} reader;

static void get(reader *r, void *dst, size_t n)
{
    if (n == 0)
        return;
    if (r->bad || r->used + n > r->size) {
        r->bad = 1;
        memset(dst, 0, n);
        return;
    }
    memcpy(dst, r->p + r->used, n);
    r->used += n;
}

static void write_state(const cst_model *m, writer *w)
{
    const unsigned magic = STATE_MAGIC, version = STATE_VERSION;
    const int counts[3] = {CST_NUM_PARAMS, CST_NUM_SIGNALS, N_EV};
    put(w, &magic, sizeof magic);
    put(w, &version, sizeof version);
    put(w, counts, sizeof counts);
    put(w, m->p, sizeof m->p);
    const double solver[3] = {m->rtol, m->max_step, m->fixed_step};
    put(w, solver, sizeof solver);
    put(w, &m->htc.nf, sizeof(int));
    put(w, &m->htc.nn, sizeof(int));
    put(w, m->htc.force, (size_t)m->htc.nf * sizeof(double));
    put(w, m->htc.speed, (size_t)m->htc.nn * sizeof(double));
    put(w, m->htc.values, (size_t)m->htc.nf * (size_t)m->htc.nn * sizeof(double));
    for (int s = 0; s < CST_NUM_SIGNALS; s++) {
        put(w, &m->sig[s].n, sizeof(int));
        put(w, &m->sig[s].interp, sizeof(int));
        put(w, m->sig[s].t, (size_t)m->sig[s].n * sizeof(double));
        put(w, m->sig[s].v, (size_t)m->sig[s].n * sizeof(double));
    }
    put(w, &m->initialized, sizeof(int));
    if (!m->initialized)
        return;
    const ros_work *r = m->w;
    put(w, &m->t0, sizeof(double));
    put(w, &r->t, sizeof(double));
    put(w, &r->h, sizeof(double));
    put(w, &m->n, sizeof(int));
    put(w, r->y, (size_t)m->n * sizeof(double));
    put(w, &r->stats, sizeof r->stats);
    put(w, &r->zeno_t0, sizeof(double));
    put(w, &r->zeno_count, sizeof(int));
#define PUT(field) put(w, &m->field, sizeof m->field);
    STATE_MODES(PUT)
    put(w, &m->anchor, sizeof(double));
    put(w, &m->ndbp, sizeof(int));
    put(w, m->dbp, (size_t)m->ndbp * sizeof(double));
    put(w, &m->hist.count, sizeof(int));
    put(w, &m->hist.min_spacing, sizeof(double));
    for (int i = 0; i < m->hist.count; i++) {
        const int k = (m->hist.start + i) % m->hist.cap;
        put(w, &m->hist.t[k], sizeof(double));
        put(w, &m->hist.v[k], sizeof(double));
    }
    STATE_BOOK(PUT)
#undef PUT
    put(w, &m->nev, sizeof(int));
    put(w, m->ev_t, (size_t)m->nev * sizeof(double));
    put(w, m->ev_k, (size_t)m->nev * sizeof(int));
}

size_t cst_state_size(const cst_model *m)
{
    writer w = {NULL, 0, 0};
    write_state(m, &w);
    return w.used;
}

int cst_state_save(const cst_model *m, void *buf, size_t size)
{
    writer w = {buf, size, 0};
    write_state(m, &w);
    if (w.used > size)
        return CST_E_RANGE;
    return 0;
}

static double *read_array(reader *r, int n)
{
    if (n < 0 || (size_t)n > r->size) {
        r->bad = 1;
        return NULL;
    }
    double *a = malloc((size_t)(n > 0 ? n : 1) * sizeof(double));
    if (!a) {
        r->bad = 1;
        return NULL;
    }
    get(r, a, (size_t)n * sizeof(double));
    return a;
}

int cst_state_restore(cst_model *m, const void *buf, size_t size)
{
    reader r = {buf, size, 0, 0};
    unsigned magic, version;
    int counts[3];
    get(&r, &magic, sizeof magic);
    get(&r, &version, sizeof version);
    get(&r, counts, sizeof counts);
    if (r.bad || magic != STATE_MAGIC || version != STATE_VERSION ||
        counts[0] != CST_NUM_PARAMS || counts[1] != CST_NUM_SIGNALS || counts[2] != N_EV)
        return set_error(m, CST_E_PARAM, "not a saved state of this cstsim version");
    double p[CST_NUM_PARAMS], solver[3];
    get(&r, p, sizeof p);
    get(&r, solver, sizeof solver);
    int nf, nn;
    get(&r, &nf, sizeof nf);
    get(&r, &nn, sizeof nn);
    if (nf < 0 || nn < 0 || (size_t)nf * (size_t)nn > size)
        return set_error(m, CST_E_PARAM, "saved state is damaged (HTC table)");
    double *force = read_array(&r, nf), *speed = read_array(&r, nn);
    double *values = read_array(&r, nf * nn);
    cst_signal sig[CST_NUM_SIGNALS];
    memset(sig, 0, sizeof sig);
    for (int s = 0; s < CST_NUM_SIGNALS && !r.bad; s++) {
        get(&r, &sig[s].n, sizeof(int));
        get(&r, &sig[s].interp, sizeof(int));
        sig[s].t = read_array(&r, sig[s].n);
        sig[s].v = read_array(&r, sig[s].n);
    }
    int initialized = 0;
    get(&r, &initialized, sizeof(int));
    int rc = 0;
    if (r.bad) {
        rc = set_error(m, CST_E_PARAM, "saved state is truncated or damaged");
    } else {
        free_setup(m);
        memcpy(m->p, p, sizeof p);
        m->rtol = solver[0];
        m->max_step = solver[1];
        m->fixed_step = solver[2];
        m->htc = (htc_table){nf, nn, force, speed, values};
        force = speed = values = NULL;
        memcpy(m->sig, sig, sizeof sig);
        memset(sig, 0, sizeof sig);
        m->initialized = 0;
    }
    free(force);
    free(speed);
    free(values);
    for (int s = 0; s < CST_NUM_SIGNALS; s++) {
        free(sig[s].t);
        free(sig[s].v);
    }
    if (rc || !initialized)
        return rc;

    double t0;
    get(&r, &t0, sizeof t0);
    if ((rc = model_initialize(m, t0)))
        return rc;
    ros_work *w = m->w;
    int n;
    get(&r, &w->t, sizeof(double));
    get(&r, &w->h, sizeof(double));
    get(&r, &n, sizeof n);
    if (r.bad || n != m->n)
        return set_error(m, CST_E_PARAM, "saved state does not fit this model");
    get(&r, w->y, (size_t)n * sizeof(double));
    get(&r, &w->stats, sizeof w->stats);
    get(&r, &w->zeno_t0, sizeof(double));
    get(&r, &w->zeno_count, sizeof(int));
#define GET(field) get(&r, &m->field, sizeof m->field);
    STATE_MODES(GET)
    get(&r, &m->anchor, sizeof(double));
    get(&r, &m->ndbp, sizeof(int));
    if (m->ndbp < 0 || m->ndbp > CST_DELAYED_BP_CAP)
        return set_error(m, CST_E_PARAM, "saved state is damaged (breakpoints)");
    get(&r, m->dbp, (size_t)m->ndbp * sizeof(double));
    int count;
    get(&r, &count, sizeof count);
    get(&r, &m->hist.min_spacing, sizeof(double));
    if (count < 0 || count > CST_HISTORY_CAP || (count > 0 && !m->hist.t))
        return set_error(m, CST_E_PARAM, "saved state is damaged (HTC history)");
    m->hist.start = 0;
    m->hist.count = count;
    for (int i = 0; i < count; i++) {
        get(&r, &m->hist.t[i], sizeof(double));
        get(&r, &m->hist.v[i], sizeof(double));
    }
    STATE_BOOK(GET)
#undef GET
    get(&r, &m->nev, sizeof(int));
    if (m->nev < 0 || m->nev > CST_EVENT_LOG_CAP)
        return set_error(m, CST_E_PARAM, "saved state is damaged (event log)");
    get(&r, m->ev_t, (size_t)m->nev * sizeof(double));
    get(&r, m->ev_k, (size_t)m->nev * sizeof(int));
    if (r.bad)
        return set_error(m, CST_E_PARAM, "saved state is truncated");
    return 0;
}

/*
 * Saving and restoring a whole model (FMU get/set/serialise state).
 *
 * Layout: magic, version, the setup (parameters, solver settings, HTC table,
 * motor curve, signals) and, for an initialised model, the run state (time, step size,
 * state vector, discrete modes, delayed breakpoints, HTC history, bookkeeping).
 * Restoring re-initialises from the setup, which rebuilds every derived value
 * and buffer identically, then overwrites the run state.  A saved state is
 * hostile until checked: nothing of the model is touched before the setup part
 * has been read in full.
 */
#include "internal.h"

#include <stdlib.h>
#include <string.h>

#define STATE_MAGIC 0x53545343u /* "CSTS" */
#define STATE_VERSION 8u /* 8: the cooling's temperatures before an elastic belt */
/* the discrete modes and the running summaries, saved and restored field by field */
#define STATE_MODES(X) \
    X(m_ring) X(m_car) X(m_rpi) X(m_mpi) X(m_eng) X(m_lag) X(m_trend) X(m_cell_f) X(m_cell_n)
#define STATE_BOOK(X)                                                                      \
    X(T0) X(ke0) X(peak_T) X(peak_t) X(lockup_t) X(breakaway_t) X(edge_t) X(acct_t) X(slip_dur)   \
        X(edge_dur) X(peak_at_edge) X(peak_out) X(peak_sump) X(peak_current) X(Td0) X(Tpo0)      \
            X(Ts0) X(dmg_t) X(ox_index) X(above_time) X(above_ks) X(dmg_ox_rate) X(dmg_gap)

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

/* A delay's history, oldest sample first. */
static void put_history(writer *w, const htc_history *h)
{
    put(w, &h->count, sizeof(int));
    put(w, &h->min_spacing, sizeof(double));
    for (int i = 0; i < h->count; i++) {
        const int k = (h->start + i) % h->cap;
        put(w, &h->t[k], sizeof(double));
        put(w, &h->v[k], sizeof(double));
    }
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
    const int has_current = m->curve.I != NULL;
    put(w, &m->curve.n, sizeof(int));
    put(w, &has_current, sizeof(int));
    put(w, m->curve.s, (size_t)m->curve.n * sizeof(double));
    put(w, m->curve.T, (size_t)m->curve.n * sizeof(double));
    if (has_current)
        put(w, m->curve.I, (size_t)m->curve.n * sizeof(double));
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
    put_history(w, &m->hist);
    put_history(w, &m->hist_f); /* groove flow's delayed force (C8); empty otherwise */
    STATE_BOOK(PUT)
#undef PUT
    put(w, m->belt_sum, sizeof m->belt_sum); /* the belt's extremes so far (NaN: no belt) */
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
    if (m->n_drives > 0 || m->host)
        return CST_E_STATE;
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

/* The setup part of a saved state, read aside: nothing of the model is
 * touched until it has been read in full. */
typedef struct saved_setup {
    double p[CST_NUM_PARAMS], solver[3];
    htc_table htc;
    int curve_n, curve_current; /* the motor curve's points as written, and whether with currents */
    double *curve_s, *curve_T, *curve_I;
    motor_curve curve; /* set up from them by check_setup */
    cst_signal sig[CST_NUM_SIGNALS];
    int initialized;
} saved_setup;

static void free_saved_setup(saved_setup *s)
{
    free(s->htc.force);
    free(s->htc.speed);
    free(s->htc.values);
    free(s->curve_s);
    free(s->curve_T);
    free(s->curve_I);
    motor_curve_free(&s->curve);
    for (int k = 0; k < CST_NUM_SIGNALS; k++) {
        free(s->sig[k].t);
        free(s->sig[k].v);
    }
    memset(s, 0, sizeof *s);
}

/* Magic, version and the table sizes this build has. */
static int read_header(reader *r)
{
    unsigned magic, version;
    int counts[3];
    get(r, &magic, sizeof magic);
    get(r, &version, sizeof version);
    get(r, counts, sizeof counts);
    return !r->bad && magic == STATE_MAGIC && version == STATE_VERSION &&
           counts[0] == CST_NUM_PARAMS && counts[1] == CST_NUM_SIGNALS && counts[2] == N_EV;
}

/* Every number of the setup within the rules the setters apply (cst_set_param's
 * values, cst_set_solver, cst_set_htc_table, cst_set_motor_curve, cst_set_signal and
 * cst_set_input); returns the reason it fails, or NULL.  Sets up the motor curve. */
static const char *check_setup(saved_setup *s)
{
    for (int i = 0; i < CST_NUM_PARAMS; i++)
        if (cst_check_value(i, s->p[i], NULL, 0) > 0)
            return "saved state is damaged (a parameter breaks its rule)";
    if (!(s->solver[0] > 0.0 && s->solver[0] < 1.0) || !(s->solver[1] >= 0.0) ||
        !(s->solver[2] >= 0.0) || !isfinite(s->solver[1]) || !isfinite(s->solver[2]))
        return "saved state is damaged (solver settings)";
    const htc_table *h = &s->htc;
    for (int i = 0; i < h->nf; i++)
        if (!isfinite(h->force[i]) || (i > 0 && !(h->force[i] > h->force[i - 1])))
            return "saved state is damaged (HTC table)";
    for (int i = 0; i < h->nn; i++)
        if (!isfinite(h->speed[i]) || (i > 0 && !(h->speed[i] > h->speed[i - 1])))
            return "saved state is damaged (HTC table)";
    for (int i = 0; i < h->nf * h->nn; i++)
        if (!isfinite(h->values[i]) || h->values[i] < 0.0)
            return "saved state is damaged (HTC table)";
    char why[CST_ERR_SIZE];
    if (s->curve_n > 0 && motor_curve_set(&s->curve, s->curve_n, s->curve_s, s->curve_T,
                                          s->curve_current ? s->curve_I : NULL, why,
                                          (int)sizeof why) != 0)
        return "saved state is damaged (motor curve)";
    for (int k = 0; k < CST_NUM_SIGNALS; k++) {
        const cst_signal *g = &s->sig[k];
        if (g->n > 0 && g->interp != CST_INTERP_LINEAR && g->interp != CST_INTERP_PREVIOUS)
            return "saved state is damaged (a signal)";
        for (int i = 0; i < g->n; i++) {
            /* an input (cst_set_input) is one point at t = -inf */
            const int input = g->n == 1 && g->t[0] == -INFINITY;
            if ((!input && !isfinite(g->t[i])) || !isfinite(g->v[i]) ||
                fabs(g->v[i]) > CST_PLAUSIBLE_MAX || (i > 0 && g->t[i] < g->t[i - 1]))
                return "saved state is damaged (a signal)";
        }
    }
    if (s->initialized != 0 && s->initialized != 1)
        return "saved state is damaged (initialised flag)";
    return NULL;
}

/* Parameters, solver settings, HTC table, motor curve and signals; returns the
 * reason it failed, or NULL. */
static const char *read_setup(reader *r, saved_setup *s)
{
    get(r, s->p, sizeof s->p);
    get(r, s->solver, sizeof s->solver);
    int nf, nn;
    get(r, &nf, sizeof nf);
    get(r, &nn, sizeof nn);
    if (nf < 0 || nn < 0 || (nf == 0) != (nn == 0) || (size_t)nf * (size_t)nn > r->size)
        return "saved state is damaged (HTC table)";
    s->htc.nf = nf;
    s->htc.nn = nn;
    s->htc.force = read_array(r, nf); /* in this order: one statement each */
    s->htc.speed = read_array(r, nn);
    s->htc.values = read_array(r, nf * nn);
    get(r, &s->curve_n, sizeof(int));
    get(r, &s->curve_current, sizeof(int));
    if (s->curve_n < 0 || (s->curve_current != 0 && s->curve_current != 1))
        return "saved state is damaged (motor curve)";
    s->curve_s = read_array(r, s->curve_n);
    s->curve_T = read_array(r, s->curve_n);
    s->curve_I = read_array(r, s->curve_current ? s->curve_n : 0);
    for (int k = 0; k < CST_NUM_SIGNALS && !r->bad; k++) {
        get(r, &s->sig[k].n, sizeof(int));
        get(r, &s->sig[k].interp, sizeof(int));
        s->sig[k].t = read_array(r, s->sig[k].n);
        s->sig[k].v = read_array(r, s->sig[k].n);
    }
    get(r, &s->initialized, sizeof(int));
    if (r->bad)
        return "saved state is truncated or damaged";
    return check_setup(s);
}

/* The model takes over the setup read (and s is left empty). */
static void adopt_setup(cst_model *m, saved_setup *s)
{
    model_free_setup(m);
    memcpy(m->p, s->p, sizeof s->p);
    m->rtol = s->solver[0];
    m->max_step = s->solver[1];
    m->fixed_step = s->solver[2];
    m->htc = s->htc;
    m->curve = s->curve;
    free(s->curve_s);
    free(s->curve_T);
    free(s->curve_I);
    memcpy(m->sig, s->sig, sizeof s->sig);
    memset(s, 0, sizeof *s);
    m->initialized = 0;
}

/* A time of the bookkeeping: finite, or NaN for "not yet" (lockup, peak, ...). */
static int time_or_nan(double t)
{
    return isnan(t) || (isfinite(t) && fabs(t) <= CST_TIME_LIMIT);
}

/* The discrete modes within their enumerations (cst_model.h, cst_components.h),
 * the table cells within the table. */
static int modes_ok(const cst_model *m)
{
    const int cells_f = m->htc.nf > 1 ? m->htc.nf - 1 : 0;
    const int cells_n = m->htc.nn > 1 ? m->htc.nn - 1 : 0;
    return m->m_ring >= RING_SLIP_POS && m->m_ring <= RING_LOCKED && m->m_car >= CAR_FREE &&
           m->m_car <= CAR_STUCK && m->m_rpi >= PI_FREE && m->m_rpi <= PI_LOW &&
           m->m_mpi >= PI_FREE && m->m_mpi <= PI_LOW && (m->m_eng == 0 || m->m_eng == 1) &&
           (m->m_lag == LAG_RISE || m->m_lag == LAG_FALL) &&
           (m->m_trend == TREND_UP || m->m_trend == TREND_DOWN) &&
           m->m_cell_f >= (cells_f ? -1 : 0) && m->m_cell_f <= cells_f &&
           m->m_cell_n >= (cells_n ? -1 : 0) && m->m_cell_n <= cells_n;
}

static int all_finite(const double *x, int n)
{
    for (int i = 0; i < n; i++)
        if (!isfinite(x[i]))
            return 0;
    return 1;
}

/* A delay's history as put_history wrote it; 0, or 1 if damaged (a count out of range,
 * a number not finite). */
static int get_history(reader *r, htc_history *h)
{
    int count;
    get(r, &count, sizeof count);
    get(r, &h->min_spacing, sizeof(double));
    if (count < 0 || count > CST_HISTORY_CAP || (count > 0 && !h->t) ||
        !isfinite(h->min_spacing))
        return 1;
    h->start = 0;
    for (int i = 0; i < count; i++) {
        get(r, &h->t[i], sizeof(double));
        get(r, &h->v[i], sizeof(double));
        if (!isfinite(h->t[i]) || !isfinite(h->v[i]))
            return 1;
    }
    h->count = count;
    if (h->hunt)
        *h->hunt = 0;
    return 0;
}

/* The run state of a model initialised from the saved setup: solver, modes,
 * delayed breakpoints, HTC history, bookkeeping and event log.  Every count is
 * read aside and checked before it is used, every number checked (finite, or
 * NaN where the bookkeeping says "not yet"); a failure leaves the model to
 * cst_state_restore, which puts the earlier one back. */
static int read_run_state(cst_model *m, reader *r)
{
    ros_work *w = m->w;
    int n;
    double t, h;
    get(r, &t, sizeof(double));
    get(r, &h, sizeof(double));
    get(r, &n, sizeof n);
    if (r->bad || n != m->n)
        return set_error(m, CST_E_PARAM, "saved state does not fit this model");
    /* h is 0 before the first step (and under Model Exchange) */
    if (!isfinite(t) || fabs(t) > CST_TIME_LIMIT || !(h >= 0.0) || !isfinite(h))
        return set_error(m, CST_E_PARAM, "saved state is damaged (time or step size)");
    w->t = t;
    w->h = h;
    get(r, w->y, (size_t)n * sizeof(double));
    if (!all_finite(w->y, n))
        return set_error(m, CST_E_PARAM, "saved state is damaged (a state is not finite)");
    get(r, &w->stats, sizeof w->stats);
    get(r, &w->zeno_t0, sizeof(double));
    get(r, &w->zeno_count, sizeof(int));
#define GET(field) get(r, &m->field, sizeof m->field);
    STATE_MODES(GET)
    get(r, &m->anchor, sizeof(double));
    /* zeno_t0 is -inf before the first event */
    if (r->bad || !modes_ok(m) || !(w->zeno_t0 == -INFINITY || time_or_nan(w->zeno_t0)) ||
        w->zeno_count < 0 ||
        !isfinite(m->anchor))
        return set_error(m, CST_E_PARAM, "saved state is damaged (discrete modes)");
    int ndbp;
    get(r, &ndbp, sizeof ndbp);
    if (ndbp < 0 || ndbp > CST_DELAYED_BP_CAP)
        return set_error(m, CST_E_PARAM, "saved state is damaged (breakpoints)");
    get(r, m->dbp, (size_t)ndbp * sizeof(double));
    m->ndbp = ndbp;
    if (!all_finite(m->dbp, ndbp))
        return set_error(m, CST_E_PARAM, "saved state is damaged (breakpoints)");
    if (get_history(r, &m->hist) || get_history(r, &m->hist_f))
        return set_error(m, CST_E_PARAM, "saved state is damaged (HTC history)");
    STATE_BOOK(GET)
#undef GET
    if (!isfinite(m->T0) || !isfinite(m->ke0) || !isfinite(m->peak_T) ||
        !time_or_nan(m->peak_t) || !time_or_nan(m->lockup_t) || !time_or_nan(m->breakaway_t) ||
        !time_or_nan(m->edge_t) || !time_or_nan(m->acct_t) || !isfinite(m->slip_dur) ||
        !isfinite(m->edge_dur) || (m->peak_at_edge != 0 && m->peak_at_edge != 1))
        return set_error(m, CST_E_PARAM, "saved state is damaged (bookkeeping)");
    get(r, m->belt_sum, sizeof m->belt_sum);
    for (int i = 0; i < CST_NUM_BELT_SUMMARY; i++) /* NaN "not yet", +-inf before a row */
        if (isfinite(m->belt_sum[i]) && fabs(m->belt_sum[i]) > CST_PLAUSIBLE_MAX)
            return set_error(m, CST_E_PARAM, "saved state is damaged (belt summary)");
    int nev;
    get(r, &nev, sizeof nev);
    if (nev < 0 || nev > CST_EVENT_LOG_CAP)
        return set_error(m, CST_E_PARAM, "saved state is damaged (event log)");
    get(r, m->ev_t, (size_t)nev * sizeof(double));
    get(r, m->ev_k, (size_t)nev * sizeof(int));
    m->nev = nev;
    for (int i = 0; i < nev; i++)
        if (!isfinite(m->ev_t[i]) || m->ev_k[i] < CST_EV_LOCKUP ||
            m->ev_k[i] > CST_EV_CARRIER_BACK)
            return set_error(m, CST_E_PARAM, "saved state is damaged (event log)");
    if (r->bad)
        return set_error(m, CST_E_PARAM, "saved state is truncated");
    if (r->used != r->size)
        return set_error(m, CST_E_PARAM, "saved state has %zu bytes more than it holds",
                         r->size - r->used);
    return 0;
}

/* Restore without a safety copy. */
static int restore(cst_model *m, const void *buf, size_t size)
{
    reader r = {buf, size, 0, 0};
    if (!read_header(&r))
        return set_error(m, CST_E_PARAM, "not a saved state of this cstsim version");
    saved_setup s;
    memset(&s, 0, sizeof s);
    const char *why = read_setup(&r, &s);
    if (why) {
        free_saved_setup(&s);
        return set_error(m, CST_E_PARAM, "%s", why);
    }
    const int initialized = s.initialized;
    adopt_setup(m, &s);
    if (!initialized) {
        if (r.used != r.size)
            return set_error(m, CST_E_PARAM, "saved state has %zu bytes more than it holds",
                             r.size - r.used);
        return 0;
    }
    double t0;
    get(&r, &t0, sizeof t0);
    if (r.bad || !isfinite(t0) || fabs(t0) > CST_TIME_LIMIT)
        return set_error(m, CST_E_PARAM, "saved state is damaged (start time)");
    const int rc = model_initialize(m, t0);
    return rc ? rc : read_run_state(m, &r);
}

/* A refused state leaves the model as it was: the setup is read and checked
 * aside, and a failure after that puts back a copy of the model taken first. */
int cst_state_restore(cst_model *m, const void *buf, size_t size)
{
    if (m->n_drives > 0 || m->host)
        return set_error(m, CST_E_STATE, "several drives on one belt have no saved states");
    if (!buf)
        return set_error(m, CST_E_PARAM, "no saved state given");
    const size_t n = cst_state_size(m);
    unsigned char *backup = malloc(n);
    if (!backup || cst_state_save(m, backup, n) != 0) {
        free(backup);
        return set_error(m, CST_E_MEMORY, "out of memory for a copy of the model");
    }
    const int rc = restore(m, buf, size);
    if (rc) {
        char why[CST_ERR_SIZE];
        memcpy(why, m->err, sizeof why);
        why[sizeof why - 1] = '\0';
        const int back = restore(m, backup, n);
        free(backup);
        set_error(m, rc, "%s", why);
        return back ? CST_E_STATE : rc; /* the copy of a good model is always taken back */
    }
    free(backup);
    return 0;
}

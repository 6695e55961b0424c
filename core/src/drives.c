/*
 * Several drives on one elastic belt (docs/model.md section 14).
 *
 * The master is a model like any other: its drive turns the head pulley and
 * its ring-speed controller runs the start.  A follower is a model of its own
 * (gearbox, clutch, thermal model, valve, motor: its own parameters) attached
 * with cst_add_drive.  Its carrier turns the tail pulley of the master's belt
 * or a pulley on its carry strand, and its clutch tracks a set share of the
 * master's carrier torque.  The
 * master's and its followers' states lie in one vector, each model's at its
 * own indices (a follower's from its base), so that every model evaluates
 * itself on the whole vector; the solver is the master's, and its callbacks
 * here pass each piece of work to the model it belongs to: the right-hand
 * sides, N_EV event functions per model, modes, breakpoints, the bookkeeping
 * of accepted steps and the output rows.
 */
#include "internal.h"

#include <stdio.h>
#include <string.h>

/* ---- coupling ------------------------------------------------------------------ */

/* A follower's node of its master's belt: N for the tail pulley, the carry
 * node nearest drive.distance from the head for an intermediate drive (0 if
 * it falls on neither, which drives_check refuses). */
int drives_node(const cst_model *f)
{
    const cst_model *h = f->host;
    const int n = (int)h->p[CST_P_BELT_ELEMENTS];
    if ((int)P(f, DRIVE_POSITION) == CST_DRIVE_TAIL)
        return n;
    const double l = h->p[CST_P_BELT_LENGTH] / (n > 0 ? n : 1);
    const double k = floor(P(f, DRIVE_DISTANCE) / l + 0.5);
    return k >= 1.0 && k <= n - 1 ? (int)k : 0;
}

/* The nodes the followers turn and their speeds (-r omega_C of each carrier), in
 * buf; NULL without followers. */
const belt_pins *drives_pins(const cst_model *m, const double *y, belt_pins *buf)
{
    if (m->n_drives == 0)
        return NULL;
    buf->count = m->n_drives;
    for (int i = 0; i < m->n_drives; i++) {
        buf->node[i] = m->drive[i]->drive_node;
        buf->v[i] = -m->belt.r * y[m->drive[i]->ix_wC];
    }
    return buf;
}

/* A follower's carrier torque from the belt [N m]: its pulley's braking force
 * at its radius, the pulley turning with the carrier at wC. */
double drives_follower_torque(const cst_model *f, const double *y, double wC)
{
    const cst_model *h = f->host;
    const belt_line *b = &h->belt;
    belt_pins pins = {0, {0}, {0}};
    drives_pins(h, y, &pins);
    for (int i = 0; i < pins.count; i++)
        if (pins.node[i] == f->drive_node)
            pins.v[i] = -b->r * wC;
    return b->r * belt_node_force(b, y + h->ix_belt, -b->r * y[h->ix_wC], &pins, f->drive_node);
}

/* The tight- and slack-side tensions at a follower's pulley [N] (belt_pulley_sides of
 * the elements either side of its node). */
void drives_pulley_tensions(const cst_model *f, const double *y, double *t1, double *t2)
{
    const cst_model *h = f->host;
    const belt_line *b = &h->belt;
    belt_pins pins = {0, {0}, {0}};
    drives_pins(h, y, &pins);
    double t_in, t_out, v;
    belt_node_tensions(b, y + h->ix_belt, -b->r * y[h->ix_wC], &pins, f->drive_node, &t_in,
                       &t_out, &v);
    belt_pulley_sides(t_in, t_out, t1, t2);
}

/* A follower's pulley's Euler-Eytelwein limit e^(mu theta): its own belt.pulley_friction
 * and belt.wrap_angle (the master's unless its overrides give others). */
double drives_slip_limit(const cst_model *f)
{
    return exp(P(f, BELT_PULLEY_FRICTION) * P(f, BELT_WRAP_ANGLE));
}

/* The largest tension of steady running for the master's belt with its followers at
 * their set shares (belt_steady_max_tension, (D8)); without followers the head's T1
 * of docs/model.md section 12.1. */
double drives_steady_tension(const cst_model *m)
{
    const belt_line *b = &m->belt;
    if (m->n_drives == 0)
        return b->T_steady;
    int node[CST_MAX_DRIVES];
    double share[CST_MAX_DRIVES];
    for (int i = 0; i < m->n_drives; i++) {
        node[i] = m->drive[i]->drive_node;
        share[i] = P(m->drive[i], DRIVE_SHARE);
    }
    return belt_steady_max_tension(b, b->drives, m->n_drives, node, share);
}

/* The carrier torque a drive's clutch gives [N m]: (1 + alpha) times the
 * clutch torque (the planetary's lever, Eq. 3.9 at rest).  A follower's own is
 * read from its state: the slip torque at its pressure, or, with the ring
 * held, the belt's torque on its carrier. */
static double own_drive_torque(const cst_model *f, const double *y, const alg *a)
{
    if (f->m_ring == RING_LOCKED)
        return drives_follower_torque(f, y, a->wC);
    const double F = f->m_eng ? clutch_applied_force(P(f, PISTON_AREA), y[f->ix_p],
                                                     P(f, RETURN_SPRING_FORCE))
                              : 0.0;
    const double cap = clutch_capacity(&f->clutch, a->mu, F);
    return (1.0 + f->alpha) * clutch_slip_torque(&f->clutch, cap, a->wR,
                                                 f->m_ring == RING_SLIP_NEG);
}

/* The share controller's error, in pressure [Pa] (docs/model.md, (D3)-(D5)):
 * the carrier torque the follower should give, s times the master's faded by
 * the speed limit, less its own, over the carrier torque one pascal more
 * gives, (1 + alpha) mu R_e N_f A_p at the current friction coefficient. */
double drives_share_error(const cst_model *f, double t, const double *y, const alg *a)
{
    cst_model *h = f->host;
    const belt_line *b = &h->belt;
    alg am;
    if (model_eval(h, t, y, &am) != 0)
        return 0.0;
    const double tau_master = (1.0 + h->alpha) * am.tau[2];
    const double v_head = -b->r * am.wC, v_own = -b->r * a->wC;
    const double delta = P(f, DRIVE_SPEED_LIMIT);
    const double ahead = (v_own - v_head) / dmax(b->v_nominal, 1e-6) - delta;
    const double fade = dmin(1.0, dmax(0.0, 1.0 - ahead / delta));
    const double per_pa =
        (1.0 + f->alpha) * dmax(a->mu, 1e-3) * f->clutch.arm * P(f, PISTON_AREA);
    return (P(f, DRIVE_SHARE) * fade * tau_master - own_drive_torque(f, y, a)) / per_pa;
}

/* ---- rules ------------------------------------------------------------------------ */

void drives_check(const cst_model *m, problems *pr)
{
    const int tail = (int)P(m, DRIVE_POSITION) == CST_DRIVE_TAIL;
    if (!m->host) {
        if (m->n_drives > 0 && (int)P(m, DRIVE_POSITION) != CST_DRIVE_HEAD)
            problem(pr, "drive.position",
                    "the master (the first drive) sits on the head pulley: give \"head\"");
        if (m->n_drives > 0 && !((int)P(m, KINEMATICS) == CST_KIN_GEARBOX &&
                                 (int)P(m, LOAD_MODEL) == CST_LOAD_BELT &&
                                 P(m, BELT_ELEMENTS) >= 1.0))
            problem(pr, "belt.elements",
                    "several drives need the elastic belt (load.model = belt, belt.elements "
                    ">= 1; got %g)",
                    P(m, BELT_ELEMENTS));
        if (m->n_drives > 0 && (int)P(m, CLUTCH_CONTROL) != CST_CTRL_PRESSURE_PI)
            problem(pr, "scenario.clutch_control",
                    "several drives need pressure-pi: the master's ring-speed loop runs the "
                    "start");
        return;
    }
    const int carry = (int)P(m, DRIVE_POSITION) == CST_DRIVE_CARRY;
    if (!tail && !carry)
        problem(pr, "drive.position",
                "a follower drive sits on the tail pulley or on the carry strand: give "
                "\"tail\" or \"carry\" (a second drive on the head pulley is belt.drives)");
    const double n_el = m->host->p[CST_P_BELT_ELEMENTS], L = m->host->p[CST_P_BELT_LENGTH];
    if (carry && isnan(P(m, DRIVE_DISTANCE)))
        problem(pr, "drive.distance",
                "an intermediate drive needs its distance from the head pulley along the "
                "carry strand");
    else if (carry && n_el >= 2.0 && drives_node(m) == 0)
        problem(pr, "drive.distance",
                "%g m from the head is not at a node between the head and the tail pulley "
                "(nodes every %g m, from %g to %g m: more belt.elements give more places)",
                P(m, DRIVE_DISTANCE), L / n_el, L / n_el, L - L / n_el);
    else if (carry && n_el < 2.0)
        problem(pr, "belt.elements",
                "an intermediate drive needs at least 2 elements per strand (a node between "
                "the pulleys; got %g)",
                n_el);
    if ((int)P(m, KINEMATICS) != CST_KIN_GEARBOX || (int)P(m, LOAD_MODEL) != CST_LOAD_BELT)
        problem(pr, "load.model", "a follower drive turns the belt: give kinematics = gearbox "
                                  "and load.model = belt");
    if ((int)P(m, CLUTCH_CONTROL) != CST_CTRL_PRESSURE_PI)
        problem(pr, "scenario.clutch_control",
                "a follower's share controller acts on the clutch pressure: give pressure-pi");
    else if (!(P(m, ACTUATOR_TIME_CONSTANT) > 0.0))
        problem(pr, "actuator.time_constant",
                "a follower's share controller reads its clutch pressure: give a lag > 0 s "
                "(got %g s)",
                P(m, ACTUATOR_TIME_CONSTANT));
    const double w0 = P(m, INITIAL_CARRIER_SPEED), wh = m->host->p[CST_P_INITIAL_CARRIER_SPEED];
    if (!(w0 == wh))
        problem(pr, "initial.carrier_speed",
                "a follower starts with the belt: give the master's %g rad/s (got %g rad/s)", wh,
                w0);
    if (P(m, BELT_PULLEY_RADIUS) != m->host->p[CST_P_BELT_PULLEY_RADIUS])
        problem(pr, "belt.pulley_radius",
                "the tail pulley has the drive pulley's radius (the master's %g m; got %g m)",
                m->host->p[CST_P_BELT_PULLEY_RADIUS], P(m, BELT_PULLEY_RADIUS));
    /* the belt is the master's: of a follower's belt.* only its pulley's wrap and
     * friction (its slip check) are its own */
    for (int i = 0; i < CST_NUM_PARAMS; i++) {
        const char *key = cst_param_name(i);
        const double own = m->p[i], master = m->host->p[i];
        if (i == CST_P_BELT_PULLEY_RADIUS || i == CST_P_BELT_WRAP_ANGLE ||
            i == CST_P_BELT_PULLEY_FRICTION || strncmp(key, "belt.", 5) != 0 ||
            own == master || (isnan(own) && isnan(master)))
            continue;
        problem(pr, key,
                "is the master's belt's (%g; got %g): a follower turns the master's belt, so "
                "set it for the whole scenario; of belt.*, a drive's overrides give only its "
                "pulley's belt.wrap_angle and belt.pulley_friction (its slip check)",
                master, own);
    }
}

int cst_add_drive(cst_model *m, cst_model *f)
{
    if (!f || f == m || f->host || f->n_drives > 0 || m->host)
        return set_error(m, CST_E_PARAM,
                         "cst_add_drive: a follower is another model that is neither a "
                         "master nor a follower");
    if (m->n_drives >= CST_MAX_DRIVES - 1)
        return set_error(m, CST_E_RANGE, "at most %d drives on one belt", CST_MAX_DRIVES);
    f->host = m;
    f->initialized = 0;
    m->drive[m->n_drives++] = f;
    m->initialized = 0;
    return 0;
}

int cst_drive_set_rows(cst_model *f, double *rows, int max_rows)
{
    f->drive_rows = rows;
    f->drive_max_rows = rows ? max_rows : 0;
    return 0;
}

/* ---- initialisation ---------------------------------------------------------------- */

/* A follower's problem as the master's error, the follower named. */
static int follower_error(cst_model *m, int i, int rc)
{
    return set_error(m, rc, "drive %d: %s", i + 2, m->drive[i]->err);
}

/* model_initialize's stages for the master and each follower in turn. */
int drives_initialize(cst_model *m, double t0)
{
    if (m->host)
        return set_error(m, CST_E_STATE,
                         "a follower drive is initialised with its master (cst_initialize of "
                         "the master)");
    int rc = model_prepare(m);
    if (rc)
        return rc;
    for (int i = 0; i < m->n_drives; i++) {
        cst_model *f = m->drive[i];
        if ((rc = model_prepare(f)))
            return follower_error(m, i, rc);
        f->drive_node = drives_node(f);
        for (int j = 0; j < i; j++)
            if (m->drive[j]->drive_node == f->drive_node)
                return set_error(m, CST_E_PARAM,
                                 "drive %d: drive.position: drives %d and %d turn the same "
                                 "pulley (node %d of the belt): one drive per pulley",
                                 i + 2, j + 2, i + 2, f->drive_node);
    }
    int n = model_lay_out(m, 0);
    for (int i = 0; i < m->n_drives; i++)
        n = model_lay_out(m->drive[i], n);
    const int n_events = N_EV * (1 + m->n_drives);
    if ((rc = model_allocate(m, n, n_events)))
        return rc;
    for (int i = 0; i < m->n_drives; i++)
        if ((rc = model_allocate(m->drive[i], n, n_events)))
            return follower_error(m, i, rc);
    double *y = m->w->ys;
    model_initial_state(m, t0, y);
    for (int i = 0; i < m->n_drives; i++)
        model_initial_state(m->drive[i], t0, y);
    alg a[CST_MAX_DRIVES];
    if ((rc = model_start_state(m, t0, y, &a[0])))
        return rc;
    for (int i = 0; i < m->n_drives; i++)
        if ((rc = model_start_state(m->drive[i], t0, y, &a[i + 1])))
            return follower_error(m, i, rc);
    model_start(m, t0, y, &a[0]);
    for (int i = 0; i < m->n_drives; i++)
        model_start(m->drive[i], t0, y, &a[i + 1]);
    return 0;
}

/* ---- the rows of a run ----------------------------------------------------------------- */

void drives_run_begin(cst_model *m, double t)
{
    for (int i = 0; i < m->n_drives; i++) {
        cst_model *f = m->drive[i];
        f->rows = f->drive_rows;
        f->max_rows = f->drive_max_rows;
        f->nrows = 0;
        f->out_t0 = m->out_t0;
        f->out_dt = m->out_dt;
        f->out_end = m->out_end;
        if (f->rows && f->max_rows > 0) {
            model_outputs(f, t, m->w->y, f->rows);
            model_belt_row(f, 0, t, m->w->y);
            f->nrows = 1;
        }
    }
}

void drives_run_end(cst_model *m, int rc)
{
    for (int i = 0; i < m->n_drives; i++) {
        cst_model *f = m->drive[i];
        if (rc == 0 && f->rows && f->nrows < f->max_rows &&
            output_time(f, f->nrows) >= f->out_end) {
            model_outputs(f, f->out_end, m->w->y, f->rows + (size_t)f->nrows * CST_NUM_OUTPUTS);
            model_belt_row(f, f->nrows, f->out_end, m->w->y);
            f->nrows++;
        }
        f->rows = NULL;
        f->belt_rows = NULL; /* its pulley's rows (cst_belt_set_rows), as the master's */
        f->belt_max_rows = 0;
        f->drive_rows = NULL;
        f->drive_max_rows = 0;
    }
}

/* ---- the solver's callbacks over all the drives --------------------------------------- */

/* model k: 0 the master, 1 .. the followers */
static cst_model *part(cst_model *m, int k)
{
    return k == 0 ? m : m->drive[k - 1];
}

static int rhs(void *ctx, double t, const double *y, double *f)
{
    cst_model *m = ctx;
    for (int k = 0; k <= m->n_drives; k++) {
        const int rc = model_rhs(part(m, k), t, y, f);
        if (rc)
            return rc;
    }
    return 0;
}

static void events(void *ctx, double t, const double *y, double *g)
{
    cst_model *m = ctx;
    for (int k = 0; k <= m->n_drives; k++)
        model_events_cb(part(m, k), t, y, g + k * N_EV);
}

static int on_event(void *ctx, int k, double t, double *y)
{
    return model_on_event(part(ctx, k / N_EV), k % N_EV, t, y);
}

static int on_step(void *ctx, const ros_work *w, double t0, double t1)
{
    cst_model *m = ctx;
    for (int k = 0; k <= m->n_drives; k++) {
        const int rc = model_on_step(part(m, k), w, t0, t1);
        if (rc)
            return rc;
    }
    return 0;
}

static double next_breakpoint(void *ctx, double t)
{
    cst_model *m = ctx;
    double tb = INFINITY;
    for (int k = 0; k <= m->n_drives; k++)
        tb = dmin(tb, model_next_breakpoint(part(m, k), t));
    return tb;
}

static int on_breakpoint(void *ctx, double t, double *y)
{
    cst_model *m = ctx;
    for (int k = 0; k <= m->n_drives; k++) {
        const int rc = model_on_breakpoint(part(m, k), t, y);
        if (rc)
            return rc;
    }
    return 0;
}

static void set_anchor(void *ctx, double t)
{
    cst_model *m = ctx;
    for (int k = 0; k <= m->n_drives; k++)
        part(m, k)->anchor = t;
}

static const char *state_name(void *ctx, int i)
{
    cst_model *m = ctx;
    for (int k = 0; k <= m->n_drives; k++) {
        cst_model *d = part(m, k);
        if (i >= d->base && i < d->n_end) {
            if (k == 0)
                return model_state_name(d, i);
            snprintf(m->state_name, sizeof m->state_name, "drive %d %s", k + 1,
                     model_state_name(d, i));
            return m->state_name;
        }
    }
    return "?";
}

static const char *event_name(void *ctx, int k)
{
    (void)ctx;
    return model_event_name(k % N_EV);
}

const ros_callbacks drives_callbacks = {
    .rhs = rhs,
    .n_events = 0, /* set from the model by model_advance */
    .events = events,
    .on_event = on_event,
    .on_step = on_step,
    .next_breakpoint = next_breakpoint,
    .on_breakpoint = on_breakpoint,
    .set_anchor = set_anchor,
    .state_name = state_name,
    .event_name = event_name,
};

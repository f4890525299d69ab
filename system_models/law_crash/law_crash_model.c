/* LawCrash in C: the exact piecewise stepper of crashfmu.model.law_crash, ported
 * function by function (_settle, _load, _unload, _fly, _move, _cross, _turn), so that the
 * two builds agree to rounding. The loading curve is the bilinear one of the parameters,
 * or the table of resources/law_crash.bin (the instance's data, crashfmu_model.h's
 * ModelData): read once, checked as an attacker's file, held by a pointer that is never
 * part of an FMU state. The equations are in the model's README. */

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "crashfmu_model.h"
#include "law_crash_variables.h"

#define FREE 0
#define LOADING 1
#define UNLOADING 2
#define MAX_EVENTS_PER_STEP 100000
#ifndef M_PI  /* not C99; MSVC defines it only on request */
#define M_PI 3.14159265358979323846
#endif
#define TWO_PI (2.0 * M_PI)

/* As CURVE_RESOURCE, MAGIC and MAX_POINTS of law_crash.py; the model kit reads and checks
 * the file. */
#define CURVE_RESOURCE "law_crash.bin"
static const TableFormat CURVE_FORMAT = {
    CURVE_RESOURCE, "loading table", "points", {'C', 'F', 'M', 'U', 'L', 'A', 'W', '1'},
    24u + 8u * N_PARAMETERS,  /* the header: magic, count, final slope, starts */
    0u, 100000u};

#define P(m, name) ((m)->p[PARAM_##name])

typedef struct {
    size_t n;                      /* 0: the parameters' bilinear curve */
    double final_stiffness;        /* beyond the last point [N/m] */
    double *crush, *force;         /* the points [m], [N] */
} Table;

typedef struct {
    double p[N_PARAMETERS];
    double time, x, v, x_peak, f_ext, F_ext;
    int phase;
    double a, F, crush;
    const Table *table;            /* the instance's (bound by the core; NULL in a state) */
    /* Model Exchange's discrete state: the loading curve's piece the host's solver is on
     * (the stepper finds it from x; a solver needs it fixed between events, so that the
     * knee ahead is an event indicator's zero and the force stays one straight line up
     * to it). Not used by Co-Simulation. */
    size_t piece;
} LawCrash;

size_t model_size(void) { return sizeof(LawCrash); }

/* ------------------------------------------------------------------ the curve */

static int use_table(const LawCrash *m) { return m->table != NULL && m->table->n > 0; }

static size_t n_points(const LawCrash *m) { return use_table(m) ? m->table->n : 2u; }

static double point_crush(const LawCrash *m, size_t i) {
    if (use_table(m)) return m->table->crush[i];
    return i == 0 ? 0.0 : P(m, x_knee);
}

static double point_force(const LawCrash *m, size_t i) {
    if (use_table(m)) return m->table->force[i];
    return i == 0 ? 0.0 : P(m, k1) * P(m, x_knee);
}

static double slope_of(const LawCrash *m, size_t piece) {
    if (piece + 1 >= n_points(m)) return use_table(m) ? m->table->final_stiffness : P(m, k2);
    return (point_force(m, piece + 1) - point_force(m, piece))
           / (point_crush(m, piece + 1) - point_crush(m, piece));
}

/* bisect_right(crush, x) - 1, at least 0 */
static size_t piece_of(const LawCrash *m, double x) {
    size_t lo = 0, hi = n_points(m);  /* crush[lo] <= x < crush[hi] */
    if (!(x >= point_crush(m, 0))) return 0;
    while (hi - lo > 1) {
        size_t mid = lo + (hi - lo) / 2;
        if (point_crush(m, mid) <= x) lo = mid; else hi = mid;
    }
    return lo;
}

static double loading(const LawCrash *m, double x) {
    size_t j = piece_of(m, x);
    return point_force(m, j) + slope_of(m, j) * (x - point_crush(m, j));
}

static double depth(const LawCrash *m) { return loading(m, m->x_peak) / P(m, k_unload); }

static double permanent_set(const LawCrash *m) { return m->x_peak - depth(m); }

static void update_outputs(LawCrash *m) {
    double force = 0.0;
    if (m->phase == LOADING) {
        force = m->x > 0.0 ? loading(m, m->x) : point_force(m, 0);
    } else if (m->phase == UNLOADING) {
        force = loading(m, m->x_peak) + P(m, k_unload) * (m->x - m->x_peak);
        if (!(force > 0.0)) force = 0.0;
    }
    m->F = force;
    m->a = (P(m, mass) * P(m, g) + m->f_ext - force) / P(m, mass);
    m->crush = m->phase != FREE ? m->x : permanent_set(m);
}

static void start(LawCrash *m) {
    m->time = 0.0; m->x = 0.0; m->v = P(m, speed); m->x_peak = 0.0; m->phase = LOADING;
    m->f_ext = 0.0; m->piece = 0;
    update_outputs(m);
}

void model_defaults(void *model) {
    LawCrash *m = (LawCrash *)model;
    const Table *table = m->table;
    memset(m, 0, sizeof *m);
    for (int i = 0; i < N_PARAMETERS; i++) m->p[i] = PARAMETERS[i].start;
    m->table = table;  /* the core binds it again; kept here so defaults never drop it */
    start(m);
}

int model_initialize(void *model, char *why, size_t size) {
    LawCrash *m = (LawCrash *)model;
    if (crashfmu_check_parameters(PARAMETERS, N_PARAMETERS, m->p, why, size)) return 1;
    if (m->table == NULL) {
        snprintf(why, size, "the model has no loading table");
        return 1;
    }
    char one[40], two[40];
    if (!isfinite(P(m, mass) * P(m, g))) {
        snprintf(why, size, "mass = %s kg and g = %s m/s2 together give a weight outside "
                 "floating-point range", crashfmu_repr(P(m, mass), one),
                 crashfmu_repr(P(m, g), two));
        return 1;
    }
    if (!isfinite(P(m, k1) * P(m, x_knee))) {
        snprintf(why, size, "k1 = %s N/m and x_knee = %s m give a knee force outside "
                 "floating-point range", crashfmu_repr(P(m, k1), one),
                 crashfmu_repr(P(m, x_knee), two));
        return 1;
    }
    start(m);
    return 0;
}

/* ------------------------------------------------------------------ stepping */

static double length2(double a, double b) {  /* hypot, without glibc 2.35's symbol */
    double big = fmax(fabs(a), fabs(b)), small = fmin(fabs(a), fabs(b));
    if (big > 1e150 || big < 1e-150) {
        if (big == 0.0 || isinf(big)) return big;
        double ratio = small / big;
        return big * sqrt(1.0 + ratio * ratio);
    }
    return sqrt(a * a + b * b);
}

/* hysteresis._angle_to_crossing, as crashpulse_model.c has it. */
static double angle_to_crossing(double y0, double u0, double gap, double target,
                                double direction, double *root) {
    double scale = fmax(fabs(y0), fabs(u0));
    *root = 0.0;
    if (!(scale > 0.0)) return INFINITY;
    y0 /= scale; u0 /= scale; gap /= scale; target /= scale;
    double d = u0 * u0 - gap * (target + y0);
    if (!(d > 0.0)) return INFINITY;
    double r = sqrt(d);
    double signed_r = direction > 0.0 ? r : -r;
    *root = r * scale;
    if (u0 * direction > 0.0) {
        double t = gap / (u0 + signed_r);
        return t > 0.0 ? 2.0 * atan(t) : 0.0;
    }
    double phi = 2.0 * atan2(u0 - signed_r, target + y0);
    return phi < 0.0 ? phi + TWO_PI : phi;
}

static void move(double net, double s, double v, double mass, double tau, double *dx,
                 double *v1) {
    if (s == 0.0) {
        double accel = -net / mass;
        *dx = tau * (v + 0.5 * accel * tau);
        *v1 = v + accel * tau;
        return;
    }
    double w = sqrt(fabs(s) / mass), y0 = net / s, u0 = v / w, wt = w * tau;
    if (s > 0.0) {
        double half = sin(0.5 * wt), sn = sin(wt), cm = 2.0 * half * half;
        *dx = u0 * sn - y0 * cm;
        *v1 = v - w * (y0 * sn + u0 * cm);
        return;
    }
    double half = sinh(0.5 * wt), sh = sinh(wt), ch = 2.0 * half * half;
    *dx = u0 * sh + y0 * ch;
    *v1 = v + w * (y0 * sh + u0 * ch);
}

/* 1 and (*time, *v1) when the mass crosses the rest of the piece; 0 when it stops first */
static int cross(double net, double s, double v, double len, double mass, double *time,
                 double *v1) {
    if (isinf(len)) return 0;
    double work = net * len + 0.5 * s * len * len;
    double left = v * v - 2.0 * work / mass;
    if (!(left > 0.0)) return 0;
    *v1 = sqrt(left);
    if (s == 0.0) { *time = 2.0 * len / (v + *v1); return 1; }
    double w = sqrt(fabs(s) / mass), y0 = net / s, y1 = net / s + len;
    double u0 = v / w, u1 = *v1 / w;
    if (s > 0.0) *time = (atan2(y1, u1) - atan2(y0, u0)) / w;
    /* log1p, not log: log has a symbol of glibc 2.29, and the binary must load on 2.17 */
    else if (u0 - y0 > 0.0) *time = log1p(((u0 - y0) - (u1 - y1)) / (u1 - y1)) / w;
    else *time = log1p(((u1 + y1) - (u0 + y0)) / (u0 + y0)) / w;
    return 1;
}

static double turn(double net, double s, double v, double mass, double *dx) {
    if (s == 0.0) {
        if (!(net > 0.0)) { *dx = INFINITY; return INFINITY; }
        *dx = 0.5 * mass * v * v / net;
        return mass * v / net;
    }
    double w = sqrt(fabs(s) / mass), y0 = net / s, u0 = v / w;
    if (s > 0.0) {
        double radius = length2(y0, u0);
        *dx = y0 > 0.0 ? u0 * u0 / (radius + y0) : radius - y0;
        return (0.5 * M_PI - atan2(y0, u0)) / w;
    }
    if (!(y0 < 0.0 && u0 + y0 < 0.0)) { *dx = INFINITY; return INFINITY; }
    double y1 = -sqrt((y0 - u0) * (y0 + u0));
    *dx = y1 - y0;
    return log1p(((u0 - y0) + y1) / -y1) / w;
}

static void settle(LawCrash *m, double f) {
    for (int i = 0; i < 3; i++) {
        double x = m->x, v = m->v;
        if (m->phase == LOADING) {
            if (v < 0.0 || (v == 0.0 && f <= loading(m, x))) {
                m->x_peak = fmax(m->x_peak, x);
                m->phase = UNLOADING;
                continue;
            }
        } else if (m->phase == UNLOADING) {
            if (x >= m->x_peak && (v > 0.0 || (v == 0.0 && f > loading(m, x)))) {
                m->phase = LOADING;
                continue;
            }
            if ((x - m->x_peak) + depth(m) <= 0.0 && (v < 0.0 || (v == 0.0 && f <= 0.0))) {
                m->phase = FREE;
                continue;
            }
        } else {
            double s = permanent_set(m);
            if (x >= s && (v > 0.0 || (v == 0.0 && f > 0.0))) {
                m->phase = m->x_peak > s ? UNLOADING : LOADING;
                continue;
            }
        }
        return;
    }
}

static double load(LawCrash *m, double f, double remaining) {
    double mass = P(m, mass), x = m->x, v = m->v;
    size_t j = piece_of(m, x);
    double s = slope_of(m, j);
    double net = point_force(m, j) + s * (x - point_crush(m, j)) - f;
    double len = j + 1 < n_points(m) ? point_crush(m, j + 1) - x : INFINITY;
    double used, v_end = 0.0, dx_turn = 0.0;
    int crossed = cross(net, s, v, len, mass, &used, &v_end);
    if (!crossed) used = turn(net, s, v, mass, &dx_turn);
    if (used >= remaining) {
        double dx, v1;
        move(net, s, v, mass, remaining, &dx, &v1);
        m->x = x + dx;
        m->v = v1;
        m->x_peak = fmax(m->x_peak, m->x);
        return remaining;
    }
    if (crossed) {
        m->x = m->x_peak = point_crush(m, j + 1);
        m->v = v_end;
    } else {
        m->x = m->x_peak = x + dx_turn;
        m->v = 0.0;
        m->phase = UNLOADING;
    }
    return used;
}

static double unload(LawCrash *m, double f, double remaining) {
    double x = m->x, v = m->v, x_peak = m->x_peak, k_u = P(m, k_unload);
    double w = sqrt(k_u / P(m, mass)), d = depth(m), rebound = x - x_peak, load_ = f / k_u;
    double y0 = rebound + (d - load_), u0 = v / w, root = 0.0, root_back = 0.0;
    double angle = angle_to_crossing(y0, u0, -(rebound + d), -load_, -1.0, &root);
    int event = FREE;
    double back = angle_to_crossing(y0, u0, -rebound, d - load_, 1.0, &root_back);
    if (back < angle) { angle = back; root = root_back; event = LOADING; }
    double used = angle / w;
    if (used >= remaining) {
        double wt = w * remaining, half = sin(0.5 * wt);
        double sn = sin(wt), cm = 2.0 * half * half;
        m->x = x + (u0 * sn - y0 * cm);
        m->v = v - w * (y0 * sn + u0 * cm);
        return remaining;
    }
    if (event == FREE) {
        m->x = x_peak - d;
        m->v = -w * root;
    } else {
        m->x = x_peak;
        m->v = w * root;
    }
    m->phase = event;
    return used;
}

static double fly(LawCrash *m, double f, double remaining) {
    double accel = f / P(m, mass), s = permanent_set(m), gap = s - m->x, v = m->v;
    double disc = v * v + 2.0 * accel * gap, used = INFINITY;
    if (v > 0.0 && disc >= 0.0) used = 2.0 * gap / (v + sqrt(disc));
    else if (v <= 0.0 && accel > 0.0) used = (sqrt(fmax(disc, 0.0)) - v) / accel;
    if (used >= remaining) {
        m->x += remaining * (v + 0.5 * accel * remaining);
        m->v = v + accel * remaining;
        return remaining;
    }
    m->x = s;
    m->v = sqrt(fmax(disc, 0.0));
    m->phase = m->x_peak > s ? UNLOADING : LOADING;
    return fmax(used, 0.0);
}

static int in_contact(const LawCrash *m) { return m->phase != FREE; }

/* One step of h, or up to the first change of contact when to_event is set. */
static int step(LawCrash *m, double h, int to_event, double *used, char *why, size_t size) {
    double f_ext = m->F_ext;
    char number[40];
    if (!isfinite(f_ext)) {
        snprintf(why, size, "F_ext = %s N is not allowed: F_ext must be a finite number",
                 crashfmu_repr(f_ext, number));
        return 1;
    }
    double f = P(m, mass) * P(m, g) + f_ext;
    LawCrash start_state = *m;  /* a failed step leaves the state as it was */
    double remaining = h;
    int i;
    for (i = 0; i < MAX_EVENTS_PER_STEP; i++) {
        settle(m, f);
        int touching = in_contact(m);
        remaining -= m->phase == LOADING ? load(m, f, remaining)
                     : m->phase == UNLOADING ? unload(m, f, remaining) : fly(m, f, remaining);
        if (remaining <= 0.0) break;
        if (to_event && in_contact(m) != touching && remaining < h) break;
    }
    if (i == MAX_EVENTS_PER_STEP) {
        *m = start_state;
        snprintf(why, size, "more than %d piece ends and contact phase changes within one "
                 "step of %g s at t = %g s: take smaller communication steps",
                 MAX_EVENTS_PER_STEP, h, m->time);
        return 1;
    }
    m->f_ext = f_ext;
    update_outputs(m);
    if (!isfinite(m->x + m->v + m->a + m->F)) {
        *m = start_state;
        snprintf(why, size, "F_ext = %s N over a step of %g s drives the state beyond "
                 "floating-point range; the model cannot represent it",
                 crashfmu_repr(f_ext, number), h);
        return 1;
    }
    *used = remaining > 0.0 ? h - remaining : h;
    m->time += *used;
    return 0;
}

int model_do_step(void *model, double h, char *why, size_t size) {
    double used;
    return step((LawCrash *)model, h, 0, &used, why, size);
}

int model_do_step_to_event(void *model, double h, double *used, char *why, size_t size) {
    return step((LawCrash *)model, h, 1, used, why, size);
}

int model_get_real(const void *model, unsigned int vr, double *value) {
    const LawCrash *m = (const LawCrash *)model;
    int i = parameter_index(vr);
    if (i >= 0) { *value = m->p[i]; return 0; }
    switch (vr) {
    case VR_F_ext: *value = m->F_ext; return 0;
    case VR_x: *value = m->x; return 0;
    case VR_v: *value = m->v; return 0;
    case VR_a: *value = m->a; return 0;
    case VR_crush: *value = m->crush; return 0;
    case VR_F: *value = m->F; return 0;
    /* Under Model Exchange x_peak is the discrete state of the last turn, and the crush
     * of a loading phase is its running peak; a step of Co-Simulation keeps x_peak >= x
     * while loading, so this reads the same there. */
    case VR_x_peak: *value = m->phase == LOADING ? fmax(m->x_peak, m->x) : m->x_peak; return 0;
    case VR_f_ext_applied: *value = m->f_ext; return 0;
    default: return 1;
    }
}

int model_set_real(void *model, unsigned int vr, double value, int initialized,
                   char *why, size_t size) {
    LawCrash *m = (LawCrash *)model;
    if (vr == VR_F_ext) { m->F_ext = value; return 0; }
    if (crashfmu_set_parameter(m->p, vr, value, initialized, why, size)) return 1;
    start(m);  /* the start state follows the parameters until initialisation ends */
    return 0;
}

int model_get_integer(const void *model, unsigned int vr, int *value) {
    const LawCrash *m = (const LawCrash *)model;
    if (vr == VR_phase) { *value = m->phase; return 0; }
    return 1;
}

/* ------------------------------------------------------------------ Model Exchange
 * The same equations in continuous time, for an importer's own solver (README, "Model
 * Exchange"): the states x, v; der(x) = v, der(v) = (m g + F_ext - F) / m with F the law
 * of the present phase (and, loading, of the present piece); the phase, x_peak and the
 * piece change only at events. */

static int refused_input(const LawCrash *m, char *why, size_t size) {
    char number[40];
    if (isfinite(m->F_ext)) return 0;
    snprintf(why, size, "F_ext = %s N is not allowed: F_ext must be a finite number",
             crashfmu_repr(m->F_ext, number));
    return 1;
}

/* The loading piece of the discrete state, or the one that holds x when that is no
 * piece of the present curve (a table bound after the state was set). */
static size_t exchange_piece(const LawCrash *m) {
    return m->piece < n_points(m) ? m->piece : piece_of(m, m->x);
}

/* The contact force the solver integrates: loading, the straight line of the present
 * piece, carried on past its knee until the event there moves the piece on (so that the
 * derivatives are smooth up to each event, as a solver's error control needs); unloading
 * and free, the Co-Simulation's law. */
static double exchange_force(const LawCrash *m) {
    if (m->phase == LOADING) {
        size_t j = exchange_piece(m);
        return point_force(m, j) + slope_of(m, j) * (m->x - point_crush(m, j));
    }
    if (m->phase == UNLOADING) {
        double force = loading(m, m->x_peak) + P(m, k_unload) * (m->x - m->x_peak);
        return force > 0.0 ? force : 0.0;
    }
    return 0.0;
}

void model_get_states(const void *model, double states[]) {
    const LawCrash *m = (const LawCrash *)model;
    states[0] = m->x;
    states[1] = m->v;
}

void model_set_states(void *model, const double states[]) {
    LawCrash *m = (LawCrash *)model;
    m->x = states[0];
    m->v = states[1];
}

/* The scales of x and v: the crush of an elastic impact on the first loading stiffness
 * (the first piece's, or k1 where that is not > 0), and the impact speed; 1 where either
 * is 0 (a vehicle at rest), since a nominal must be > 0. */
void model_nominals(const void *model, double nominals[]) {
    const LawCrash *m = (const LawCrash *)model;
    double stiffness = slope_of(m, 0);
    if (!(stiffness > 0.0)) stiffness = P(m, k1);
    double speed = P(m, speed), crush = speed * sqrt(P(m, mass) / stiffness);
    nominals[0] = crush > 0.0 && isfinite(crush) ? crush : 1.0;
    nominals[1] = speed > 0.0 ? speed : 1.0;
}

int model_derivatives(const void *model, double derivatives[], char *why, size_t size) {
    const LawCrash *m = (const LawCrash *)model;
    if (refused_input(m, why, size)) return 1;
    derivatives[0] = m->v;
    derivatives[1] = (P(m, mass) * P(m, g) + m->F_ext - exchange_force(m)) / P(m, mass);
    return 0;
}

/* Three indicators, each crossing zero where the law changes:
 *   loading: [0] v, falling through 0 at the turn (to unloading at x_peak); [2] the
 *     crush left to the present piece's end c_(j+1) - x, falling through 0 at the knee
 *     (the next piece's law from there);
 *   unloading: [0] the extension x - s of the unloading line (s = x_peak - L(x_peak) /
 *     k_unload), falling through 0 at separation; [1] x_peak - x, falling through 0
 *     where the crush comes back to the loading curve (reloading);
 *   free: [0] x - s, rising through 0 at re-contact.
 * An indicator a phase does not use (and [2] on the last piece, which goes on for ever)
 * is held at 1: no crossing. */
void model_event_indicators(const void *model, double indicators[]) {
    const LawCrash *m = (const LawCrash *)model;
    double extension = (m->x - m->x_peak) + depth(m);
    size_t j = exchange_piece(m);
    indicators[0] = m->phase == LOADING ? m->v : extension;
    indicators[1] = m->phase == UNLOADING ? m->x_peak - m->x : 1.0;
    indicators[2] = m->phase == LOADING && j + 1 < n_points(m)
                    ? point_crush(m, j + 1) - m->x : 1.0;
}

/* At an event: the phase the state has entered and x_peak at a turn (settle, the same
 * rules as a step's), and while loading the piece that holds x (a knee passed, or the
 * piece reloading starts on). */
int model_event_update(void *model, int *changed, char *why, size_t size) {
    LawCrash *m = (LawCrash *)model;
    if (refused_input(m, why, size)) return 1;
    int phase = m->phase;
    double x_peak = m->x_peak;
    size_t piece = m->piece;
    settle(m, P(m, mass) * P(m, g) + m->F_ext);
    if (m->phase == LOADING) m->piece = piece_of(m, m->x);
    *changed = m->phase != phase || m->x_peak != x_peak || m->piece != piece;
    return 0;
}

/* The outputs at the time, states and input as they are now (F_ext applied as it is),
 * with the force the solver integrates. */
void model_refresh(void *model, double time) {
    LawCrash *m = (LawCrash *)model;
    m->time = time;
    m->f_ext = m->F_ext;
    double force = exchange_force(m);
    m->F = force;
    m->a = (P(m, mass) * P(m, g) + m->f_ext - force) / P(m, mass);
    m->crush = m->phase != FREE ? m->x : permanent_set(m);
}

/* ------------------------------------------------------------------ the table file */

void model_free_data(void *data) {
    Table *tb = (Table *)data;
    if (tb == NULL) return;
    free(tb->crush);
    free(tb);
}

void model_bind_data(void *model, const void *data) {
    LawCrash *m = (LawCrash *)model;
    m->table = (const Table *)data;
    if (m->time == 0.0 && m->x == 0.0) update_outputs(m);  /* the start, on this curve */
}

const char *model_note(void *model) { (void)model; return NULL; }

/* The checks of _check_curve in law_crash.py, in its words. */
static int check_values(const Table *tb, char *why, size_t size) {
    char one[40], two[40];
    for (size_t i = 0; i < tb->n; i++) {
        double c = tb->crush[i], f = tb->force[i];
        if (!isfinite(c) || !isfinite(f)) {
            snprintf(why, size, CURVE_RESOURCE ": the loading table's point %zu is (crush = "
                     "%s m, force = %s N): crush and force must be finite numbers", i,
                     crashfmu_repr(c, one), crashfmu_repr(f, two));
            return 1;
        }
        if (i == 0 && c != 0.0) {
            snprintf(why, size, CURVE_RESOURCE ": the loading table starts at crush %s m: "
                     "it must start at 0 m (first contact)", crashfmu_repr(c, one));
            return 1;
        }
        if (i > 0 && !(c > tb->crush[i - 1])) {
            snprintf(why, size, CURVE_RESOURCE ": the loading table's crush goes from %s m "
                     "to %s m at point %zu: it must increase strictly",
                     crashfmu_repr(tb->crush[i - 1], one), crashfmu_repr(c, two), i);
            return 1;
        }
        if (f < 0.0) {
            snprintf(why, size, CURVE_RESOURCE ": the loading table's force at point %zu is "
                     "%s N: it must be >= 0 N", i, crashfmu_repr(f, one));
            return 1;
        }
        if (i > 0 && !isfinite((f - tb->force[i - 1]) / (c - tb->crush[i - 1]))) {
            snprintf(why, size, CURVE_RESOURCE ": the loading table's slope between points "
                     "%zu and %zu is outside floating-point range", i - 1, i);
            return 1;
        }
    }
    if (!(tb->final_stiffness >= 0.0 && isfinite(tb->final_stiffness))) {
        snprintf(why, size, CURVE_RESOURCE ": the loading table's stiffness beyond its last "
                 "point is %s N/m: it must be a finite number >= 0 N/m",
                 crashfmu_repr(tb->final_stiffness, one));
        return 1;
    }
    return 0;
}

/* The parameters' starts the build wrote (NaN: not given), in LawTable's words: the
generated header holds the same starts; a file whose starts are out of range is refused
by both builds alike. */
static int check_starts(const double *starts, char *why, size_t size) {
    for (int k = 0; k < N_PARAMETERS; k++) {
        if (isnan(starts[k])) continue;
        char inner[400];
        if (crashfmu_check_parameters(&PARAMETERS[k], 1, &starts[k], inner, sizeof inner)) {
            snprintf(why, size, CURVE_RESOURCE ": %s", inner);
            return 1;
        }
    }
    return 0;
}

int model_load_data(const char *folder, void **data, char *why, size_t size) {
    *data = NULL;
    size_t n = 0;
    unsigned char *bytes = crashfmu_read_table(folder, &CURVE_FORMAT, &n, why, size);
    if (bytes == NULL) return 1;
    Table *tb = calloc(1, sizeof *tb);
    double *values = malloc((2u * n + 1u) * sizeof *values);
    if (tb == NULL || values == NULL) {
        free(bytes); free(tb); free(values);
        snprintf(why, size, "the loading table " CURVE_RESOURCE " cannot be read (out of "
                 "memory)");
        return 1;
    }
    tb->n = n;
    tb->crush = values;
    tb->force = values + n;
    tb->final_stiffness = crashfmu_le_double(bytes + 16);
    for (size_t i = 0; i < tb->n; i++) {
        tb->crush[i] = crashfmu_le_double(bytes + CURVE_FORMAT.header_bytes + 8u * i);
        tb->force[i] = crashfmu_le_double(bytes + CURVE_FORMAT.header_bytes + 8u * (tb->n + i));
    }
    double starts[N_PARAMETERS];
    for (int k = 0; k < N_PARAMETERS; k++) starts[k] = crashfmu_le_double(bytes + 24u + 8u * k);
    free(bytes);
    if ((tb->n > 0 && check_values(tb, why, size)) || check_starts(starts, why, size)) {
        model_free_data(tb);
        return 1;
    }
    *data = tb;
    return 0;
}

/* CrashPulse in C: the exact piecewise stepper of crashfmu.model.dynamics (with the
 * hysteresis.HystereticMass it stands on), ported.
 *
 * The Python stepper is the reference; this file follows it function by function
 * (_fast, _settle, _load and _unload as one oscillate, _fly, _angle_to_crossing) so that
 * the two builds agree to rounding. The equations are in the model's README. Variable references come from the
 * generated header, made from the same model description as the pythonfmu build's. */

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "crashfmu_model.h"
#include "crashpulse_variables.h"

#define FREE 0
#define LOADING 1
#define UNLOADING 2
#define MAX_EVENTS_PER_STEP 1000
#ifndef M_PI  /* not C99; MSVC defines it only on request */
#define M_PI 3.14159265358979323846
#endif
#define TWO_PI (2.0 * M_PI)

#define P(m, name) ((m)->p[PARAM_##name])

typedef struct {
    /* parameters, as set, in the order of the parameter table */
    double p[N_PARAMETERS];
    /* derived at initialisation (k ... omega_unload: the calculated parameters) */
    double k, k_unload, omega, omega_unload, e2, weight;
    /* state; f_ext is the force held over the last step, F_ext the input */
    double time, x, v, x_peak, f_ext, F_ext;
    int phase;
    /* outputs for the state */
    double a, F, crush;
    /* (h, sin(w h), 1 - cos(w h)) of the last step in each spring phase */
    double trig_loading[3], trig_unloading[3];
} CrashPulse;

size_t model_size(void) { return sizeof(CrashPulse); }

static double permanent_set(const CrashPulse *m) { return m->x_peak - m->x_peak * m->e2; }

/* The contact law (README, "Contact law"): the force of the phase at the present x. */
static double contact_force(const CrashPulse *m) {
    double force = 0.0;
    if (m->phase == LOADING) {
        force = m->x > 0.0 ? m->k * m->x : 0.0;
    } else if (m->phase == UNLOADING) {
        force = m->k_unload * ((m->x - m->x_peak) + m->x_peak * m->e2);
        if (!(force > 0.0)) force = 0.0;
    }
    return force;
}

static void update_outputs(CrashPulse *m) {
    double force = contact_force(m);
    m->F = force;
    m->a = (m->weight + m->f_ext - force) / P(m, mass);
    m->crush = m->phase != FREE ? m->x : permanent_set(m);
}

/* The stepper's constants, from the calculated parameters' formulas of the parameter
 * table (calculate_parameters, generated into crashpulse_variables.h). */
static void derive(CrashPulse *m) {
    double c[N_CALCULATED];
    calculate_parameters(m->p, c);
    m->omega = c[CALC_omega];
    m->omega_unload = c[CALC_omega_unload];
    m->k = c[CALC_k];
    m->k_unload = c[CALC_k_unload];
    m->e2 = P(m, e) * P(m, e);
    m->weight = P(m, mass) * P(m, g);
}

/* The state at first contact, from the parameters as they are: what a host reads in
 * Initialization Mode (v = speed, a = g) and what the first step starts from. */
static void start(CrashPulse *m) {
    derive(m);
    m->time = 0.0; m->x = 0.0; m->v = P(m, speed); m->x_peak = 0.0; m->phase = LOADING;
    m->f_ext = 0.0;
    m->trig_loading[0] = m->trig_unloading[0] = NAN;
    update_outputs(m);
}

void model_defaults(void *model) {
    CrashPulse *m = (CrashPulse *)model;
    memset(m, 0, sizeof(*m));
    for (int i = 0; i < N_PARAMETERS; i++) m->p[i] = PARAMETERS[i].start;
    start(m);
}

int model_initialize(void *model, char *why, size_t size) {
    CrashPulse *m = (CrashPulse *)model;
    if (crashfmu_check_parameters(PARAMETERS, N_PARAMETERS, m->p, why, size)) return 1;
    derive(m);
    if (!isfinite(m->weight)) {
        snprintf(why, size, "mass = %.17g kg and g = %.17g m/s2 together give a weight "
                 "m g = %.17g N, outside floating-point range", P(m, mass), P(m, g), m->weight);
        return 1;
    }
    if (!(isfinite(m->k_unload) && m->k_unload > 0.0 && isfinite(m->omega_unload)
          && m->omega_unload > 0.0 && m->k > 0.0 && m->omega > 0.0)) {
        snprintf(why, size, "mass = %.17g kg, speed = %.17g m/s, x_max = %.17g m and e = "
                 "%.17g together give stiffnesses or frequencies outside floating-point "
                 "range: k, k_unload, omega, omega_unload must be finite numbers > 0",
                 P(m, mass), P(m, speed), P(m, x_max), P(m, e));
        return 1;
    }
    start(m);
    return 0;
}

/* The length of (a, b), in place of hypot(): glibc 2.35 gave hypot a new symbol version
 * (hypot@GLIBC_2.35), and a binary that calls it does not load on an older glibc (RHEL 8
 * has 2.28, manylinux2014 2.17). So the function is avoided rather than the old version
 * bound: sqrt is correctly rounded everywhere, so every platform gets the same bits.
 * Scaled by the larger part only where its square would overflow or underflow. */
static double length(double a, double b) {
    double big = fmax(fabs(a), fabs(b)), small = fmin(fabs(a), fabs(b));
    if (big > 1e150 || big < 1e-150) {
        if (big == 0.0 || isinf(big)) return big;
        double ratio = small / big;
        return big * sqrt(1.0 + ratio * ratio);
    }
    return sqrt(a * a + b * b);
}

/* _angle_to_crossing: the first phi in [0, 2 pi) where y = target with u of the sign of
 * direction; the speed |u| there in *root. INFINITY when the level is not crossed. */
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

static int fast(CrashPulse *m, double h, double f) {
    double x = m->x, v = m->v;
    if (m->phase == FREE) {
        double s = permanent_set(m);
        if (!(x < s)) return 0;
        double accel = f / P(m, mass);
        double v1 = v + accel * h;
        double x1 = x + h * (v + 0.5 * accel * h);
        double top = (v > 0.0 && 0.0 > v1) ? x - v * v / (2.0 * accel) : (v1 >= 0.0 ? x1 : x);
        if (!(top < s && isfinite(x1 + v1))) return 0;
        m->x = x1; m->v = v1;
        return 1;
    }
    double w, y0, *cache;
    if (m->phase == LOADING) {
        if (!(v > 0.0)) return 0;
        w = m->omega; y0 = x - f / m->k; cache = m->trig_loading;
    } else {
        w = m->omega_unload;
        y0 = (x - m->x_peak) + (m->x_peak * m->e2 - f / m->k_unload);
        cache = m->trig_unloading;
    }
    if (cache[0] != h) {
        if (w * h > M_PI) return 0;
        double half = sin(0.5 * w * h);
        cache[0] = h; cache[1] = sin(w * h); cache[2] = 2.0 * half * half;
    }
    double sn = cache[1], cm = cache[2], u0 = v / w;
    double x1 = x + (u0 * sn - y0 * cm);
    double v1 = v - w * (y0 * sn + u0 * cm);
    if (m->phase == LOADING) {
        if (!(v1 > 0.0 && isfinite(x1))) return 0;
        m->x = m->x_peak = x1;
    } else {
        double rebound = x1 - m->x_peak;
        if (!(v * v1 > 0.0 && -m->x_peak * m->e2 < rebound && rebound < 0.0)) return 0;
        m->x = x1;
    }
    m->v = v1;
    return 1;
}

static void settle(CrashPulse *m, double f) {
    for (int i = 0; i < 3; i++) {
        double x = m->x, v = m->v;
        if (m->phase == LOADING) {
            if (v < 0.0 || (v == 0.0 && f <= m->k * x)) {
                m->x_peak = fmax(m->x_peak, x);
                m->phase = UNLOADING;
                continue;
            }
        } else if (m->phase == UNLOADING) {
            if (x >= m->x_peak && (v > 0.0 || (v == 0.0 && f > m->k * x))) {
                m->phase = LOADING;
                continue;
            }
            if ((x - m->x_peak) + m->x_peak * m->e2 <= 0.0
                && (v < 0.0 || (v == 0.0 && f <= 0.0))) {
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

static double oscillate(CrashPulse *m, double f, double remaining) {
    double x = m->x, v = m->v, x_peak = m->x_peak, w, y0, u0, angle, root = 0.0;
    int event;
    if (m->phase == LOADING) {
        w = m->omega;
        y0 = x - f / m->k;
        u0 = v / w;
        angle = angle_to_crossing(u0, -y0, -u0, 0.0, -1.0, &root);
        event = UNLOADING;
    } else {
        double root_back;
        w = m->omega_unload;
        double depth = x_peak * m->e2, rebound = x - x_peak, load = f / m->k_unload;
        y0 = rebound + (depth - load);
        u0 = v / w;
        angle = angle_to_crossing(y0, u0, -(rebound + depth), -load, -1.0, &root);
        event = FREE;
        double back = angle_to_crossing(y0, u0, -rebound, depth - load, 1.0, &root_back);
        if (back < angle) { angle = back; root = root_back; event = LOADING; }
    }
    double used = angle / w;
    if (used >= remaining) {
        double wt = w * remaining, half = sin(0.5 * wt);
        double sn = sin(wt), cm = 2.0 * half * half;
        m->x = x + (u0 * sn - y0 * cm);
        m->v = v - w * (y0 * sn + u0 * cm);
        if (m->phase == LOADING) m->x_peak = fmax(x_peak, m->x);
        return remaining;
    }
    if (event == UNLOADING) {
        double radius = length(y0, u0);
        m->x = m->x_peak = x + (y0 > 0.0 ? u0 * u0 / (radius + y0) : radius - y0);
        m->v = 0.0;
    } else if (event == FREE) {
        m->x = permanent_set(m);
        m->v = -w * root;
    } else {
        m->x = x_peak;
        m->v = w * root;
    }
    m->phase = event;
    return used;
}

static double fly(CrashPulse *m, double f, double remaining) {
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

static int in_contact(const CrashPulse *m) { return m->phase != FREE; }

/* 1 with why for an input the model cannot take (a non-finite F_ext), in both interfaces. */
static int refused_input(const CrashPulse *m, char *why, size_t size) {
    char number[40];
    if (isfinite(m->F_ext)) return 0;
    snprintf(why, size, "F_ext = %s N is not allowed: F_ext must be a finite number",
             crashfmu_repr(m->F_ext, number));
    return 1;
}

/* One step of h, or up to the first change of contact (contact begins or ends) when
 * to_event is set; *used is the time advanced. */
static int step(CrashPulse *m, double h, int to_event, double *used, char *why,
                size_t size) {
    double f_ext = m->F_ext;
    char number[40];
    if (refused_input(m, why, size)) return 1;
    double f = m->weight + f_ext;
    CrashPulse start = *m;  /* a failed step leaves the state as it was */
    double remaining = 0.0;  /* of the step, when it stops at an event */
    if (!fast(m, h, f)) {
        remaining = h;
        int i;
        for (i = 0; i < MAX_EVENTS_PER_STEP; i++) {
            settle(m, f);
            int touching = in_contact(m);
            remaining -= m->phase == FREE ? fly(m, f, remaining) : oscillate(m, f, remaining);
            if (remaining <= 0.0) break;
            /* A change found at no time advanced is at the communication point itself. */
            if (to_event && in_contact(m) != touching && remaining < h) break;
        }
        if (i == MAX_EVENTS_PER_STEP) {
            *m = start;
            snprintf(why, size, "more than %d contact phase changes within one step of %g s "
                     "at t = %g s: take smaller communication steps", MAX_EVENTS_PER_STEP, h,
                     m->time);
            return 1;
        }
    }
    m->f_ext = f_ext;
    update_outputs(m);
    /* The state may still be finite while its force is not (k x past 1e308). */
    if (!isfinite(m->x + m->v + m->a + m->F)) {
        *m = start;
        snprintf(why, size, "F_ext = %s N over a step of %g s drives the state beyond "
                 "floating-point range; the model cannot represent it",
                 crashfmu_repr(f_ext, number), h);
        return 1;
    }
    *used = remaining > 0.0 ? h - remaining : h;  /* remaining <= 0: the whole step */
    m->time += *used;
    return 0;
}

int model_do_step(void *model, double h, char *why, size_t size) {
    double used;
    return step((CrashPulse *)model, h, 0, &used, why, size);
}

int model_do_step_to_event(void *model, double h, double *used, char *why, size_t size) {
    return step((CrashPulse *)model, h, 1, used, why, size);
}

/* Variables by value reference (crashpulse_variables.h, generated from the model
 * description that the pythonfmu build has too). */
int model_get_real(const void *model, unsigned int vr, double *value) {
    const CrashPulse *m = (const CrashPulse *)model;
    int i = parameter_index(vr);
    if (i >= 0) { *value = m->p[i]; return 0; }
    i = calculated_index(vr);
    if (i >= 0) {  /* from the parameters as they are now, in Initialization Mode too */
        double c[N_CALCULATED];
        calculate_parameters(m->p, c);
        *value = c[i];
        return 0;
    }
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
    CrashPulse *m = (CrashPulse *)model;
    if (vr == VR_F_ext) { m->F_ext = value; return 0; }
    if (crashfmu_set_parameter(m->p, vr, value, initialized, why, size)) return 1;
    start(m);  /* the start state follows the parameters until initialisation ends */
    return 0;
}

int model_get_integer(const void *model, unsigned int vr, int *value) {
    const CrashPulse *m = (const CrashPulse *)model;
    if (vr == VR_phase) { *value = m->phase; return 0; }
    return 1;
}

/* ------------------------------------------------------------------ Model Exchange
 * The same equations in continuous time, for an importer's own solver (README,
 * "Model Exchange"): the states x, v; der(x) = v, der(v) = (m g + F_ext - F) / m with F the
 * contact law of the present phase; the phase and x_peak change only at events. */

void model_get_states(const void *model, double states[]) {
    const CrashPulse *m = (const CrashPulse *)model;
    states[0] = m->x;
    states[1] = m->v;
}

void model_set_states(void *model, const double states[]) {
    CrashPulse *m = (CrashPulse *)model;
    m->x = states[0];
    m->v = states[1];
}

/* The scales of x and v: the crush of one free impact and the impact speed. */
void model_nominals(const void *model, double nominals[]) {
    const CrashPulse *m = (const CrashPulse *)model;
    nominals[0] = P(m, x_max);
    nominals[1] = P(m, speed);
}

int model_derivatives(const void *model, double derivatives[], char *why, size_t size) {
    const CrashPulse *m = (const CrashPulse *)model;
    if (refused_input(m, why, size)) return 1;
    derivatives[0] = m->v;
    derivatives[1] = (m->weight + m->F_ext - contact_force(m)) / P(m, mass);
    return 0;
}

/* Two indicators, each crossing zero where the law changes:
 *   loading: [0] v, falling through 0 at the turn (to unloading at x_peak);
 *   unloading: [0] the spring's extension x - s (s = x_peak (1 - e^2)), falling through
 *     0 at separation; [1] x_peak - x, falling through 0 where the crush returns to the
 *     virgin curve (reloading);
 *   free: [0] x - s, rising through 0 at re-contact.
 * An indicator a phase does not use is held at 1 (no crossing). x - s is written as the
 * unloading force's own term, so the two phases meet it with the same rounding. */
void model_event_indicators(const void *model, double indicators[]) {
    const CrashPulse *m = (const CrashPulse *)model;
    double extension = (m->x - m->x_peak) + m->x_peak * m->e2;
    indicators[0] = m->phase == LOADING ? m->v : extension;
    indicators[1] = m->phase == UNLOADING ? m->x_peak - m->x : 1.0;
}

/* At an event: the phase the state has entered, and x_peak at a turn (settle, the same
 * rules as a step's). */
int model_event_update(void *model, int *changed, char *why, size_t size) {
    CrashPulse *m = (CrashPulse *)model;
    if (refused_input(m, why, size)) return 1;
    int phase = m->phase;
    double x_peak = m->x_peak;
    settle(m, m->weight + m->F_ext);
    *changed = m->phase != phase || m->x_peak != x_peak;
    return 0;
}

/* The outputs at the time, states and input as they are now (F_ext applied as it is). */
void model_refresh(void *model, double time) {
    CrashPulse *m = (CrashPulse *)model;
    m->time = time;
    m->f_ext = m->F_ext;
    update_outputs(m);
}

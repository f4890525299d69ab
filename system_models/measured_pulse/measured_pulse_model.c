/* MeasuredPulse in C: the vehicle of crashfmu.model.measured_pulse, ported. Its
 * acceleration is a recorded table, piecewise linear from t = 0, integrated exactly (a
 * cubic per interval); a = 0 past the record's end. The table is the instance's data
 * (crashfmu_model.h's ModelData): read once from resources/measured_pulse.bin, checked
 * as an attacker's file, held by a pointer that is never part of an FMU state. The
 * model's state is its time; x, v and a are computed from it when read. */

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "crashfmu_model.h"
#include "measured_pulse_variables.h"

/* The table file's name in resources/, its format's name and its counts: as
 * TABLE_RESOURCE, MAGIC and MAX_SAMPLES of measured_pulse.py (the tests give both builds
 * the same files and hold them to the same words). The model kit reads and checks it. */
#define TABLE_RESOURCE "measured_pulse.bin"
static const TableFormat TABLE_FORMAT = {
    TABLE_RESOURCE, "pulse table", "samples", {'C', 'F', 'M', 'U', 'P', 'L', 'S', '1'},
    32u,  /* the header: magic, count, speed, mass */
    2u, 1000000u};

typedef struct {
    size_t n;
    double *t, *a;                 /* the record: time [s], acceleration [m/s2] */
    double *gain_v, *gain_x;       /* its integrals once [m/s] and twice [m] to t[i] */
} Table;

typedef struct {
    double p[N_PARAMETERS];        /* speed, mass, scale */
    double time;                   /* state: time since first contact [s] */
    int noted;                     /* the end of the record was logged */
    char note[160];                /* what was logged */
    const Table *table;            /* the instance's (bound by the core; NULL in a state) */
    /* Model Exchange: the host's solver integrates x and v (exchange set by the first
     * refresh, which only a Model Exchange instance gets); Co-Simulation computes them
     * from the time when read, and never sets these. */
    int exchange;
    double x, v;
} MeasuredPulse;

size_t model_size(void) { return sizeof(MeasuredPulse); }

void model_defaults(void *model) {
    MeasuredPulse *m = (MeasuredPulse *)model;
    const Table *table = m->table;
    memset(m, 0, sizeof *m);
    for (int i = 0; i < N_PARAMETERS; i++) m->p[i] = PARAMETERS[i].start;
    m->table = table;  /* the core binds it again; kept here so defaults never drop it */
    m->v = m->p[PARAM_speed];
}

/* As _check_scaled of measured_pulse.py, in its words: a scale (or speed) that takes the
 * record or its integrals over the record (at its samples) out of floating-point range,
 * where x, v or a would be inf or NaN. */
static int check_scaled(const MeasuredPulse *m, char *why, size_t size) {
    const Table *tb = m->table;
    double peak_a = 0.0, peak_v = 0.0, peak_x = 0.0, end = tb->t[tb->n - 1];
    for (size_t i = 0; i < tb->n; i++) {
        peak_a = fmax(peak_a, fabs(tb->a[i]));
        peak_v = fmax(peak_v, fabs(tb->gain_v[i]));
        peak_x = fmax(peak_x, fabs(tb->gain_x[i]));
    }
    double scale = m->p[PARAM_scale], speed = m->p[PARAM_speed];
    char one[40], two[40], three[40], four[40], five[40], six[40];
    if (!isfinite(speed * end)) {
        snprintf(why, size, "speed = %s m/s is not allowed: over the record's %s s the "
                 "vehicle would travel beyond floating-point range; speed must be below "
                 "about %.3g m/s", crashfmu_repr(speed, one), crashfmu_repr(end, two),
                 DBL_MAX / end);
        return 1;
    }
    if (isfinite(scale * peak_a) && isfinite(speed + scale * peak_v)
        && isfinite(speed * end + scale * peak_x))
        return 0;
    snprintf(why, size, "scale = %s is not allowed: the record scaled by it leaves "
             "floating-point range (its largest |a| is %s m/s2, its integrals over its %s s "
             "reach %s m/s and %s m, at speed = %s m/s); scale must be a finite number >= 0 "
             "below about %.3g", crashfmu_repr(scale, one), crashfmu_repr(peak_a, two),
             crashfmu_repr(end, three), crashfmu_repr(peak_v, four),
             crashfmu_repr(peak_x, five), crashfmu_repr(speed, six),
             DBL_MAX / fmax(peak_a, fmax(peak_v, peak_x)));
    return 1;
}

int model_initialize(void *model, char *why, size_t size) {
    MeasuredPulse *m = (MeasuredPulse *)model;
    if (crashfmu_check_parameters(PARAMETERS, N_PARAMETERS, m->p, why, size)) return 1;
    if (m->table == NULL) {
        snprintf(why, size, "the model has no pulse table");
        return 1;
    }
    if (check_scaled(m, why, size)) return 1;
    m->time = 0.0;
    m->noted = 0;
    m->x = 0.0;
    m->v = m->p[PARAM_speed];
    return 0;
}

/* The record's acceleration at t >= 0 and its integrals once and twice from 0 to t. */
static void integrals(const Table *tb, double t, double *a, double *gv, double *gx) {
    size_t last = tb->n - 1;
    if (t >= tb->t[last]) {
        double tau = t - tb->t[last];
        *a = tau > 0.0 ? 0.0 : tb->a[last];
        *gv = tb->gain_v[last];
        *gx = tb->gain_x[last] + tb->gain_v[last] * tau;
        return;
    }
    size_t lo = 0, hi = last;  /* t[lo] <= t < t[hi] */
    while (hi - lo > 1) {
        size_t mid = lo + (hi - lo) / 2;
        if (tb->t[mid] <= t) lo = mid; else hi = mid;
    }
    double tau = t - tb->t[lo];
    double slope = (tb->a[lo + 1] - tb->a[lo]) / (tb->t[lo + 1] - tb->t[lo]);
    double g = tb->gain_v[lo], ai = tb->a[lo];
    *a = ai + slope * tau;
    *gv = g + tau * (ai + slope * tau / 2.0);
    *gx = tb->gain_x[lo] + tau * (g + tau * (ai / 2.0 + slope * tau / 6.0));
}

/* The vehicle's x, v and a at time t of the record scaled and at the impact speed. */
static void motion(const MeasuredPulse *m, double t, double *x, double *v, double *a) {
    double acc = 0.0, gv = 0.0, gx = 0.0;
    if (m->table != NULL) integrals(m->table, t, &acc, &gv, &gx);
    double speed = m->p[PARAM_speed], scale = m->p[PARAM_scale];
    *a = scale * acc;
    *v = speed + scale * gv;
    *x = speed * t + scale * gx;
}

/* The core has checked h; refused is a step whose outputs would not be finite (as
 * MeasuredPulseModel.advance, in its words), the time unchanged. */
int model_do_step(void *model, double h, char *why, size_t size) {
    MeasuredPulse *m = (MeasuredPulse *)model;
    double end = m->time + h, x, v, a;
    motion(m, end, &x, &v, &a);  /* (one look-up of the table a step, as a read costs) */
    if (!(isfinite(x) && isfinite(v) && isfinite(a))) {
        char t[40], one[40], two[40], three[40];
        snprintf(why, size, "a step of %g s to t = %s s drives the vehicle beyond "
                 "floating-point range (x = %s m, v = %s m/s, a = %s m/s2); the model "
                 "cannot represent it", h, crashfmu_repr(end, t), crashfmu_repr(x, one),
                 crashfmu_repr(v, two), crashfmu_repr(a, three));
        return 1;
    }
    m->time = end;
    return 0;
}

/* As the pythonfmu slave words it. */
const char *model_note(void *model) {
    MeasuredPulse *m = (MeasuredPulse *)model;
    if (m->noted || m->table == NULL || !(m->time > m->table->t[m->table->n - 1]))
        return NULL;
    m->noted = 1;
    char end[40];
    snprintf(m->note, sizeof m->note, "MeasuredPulse: the record ends at t = %s s; from "
             "there on a = 0 (the vehicle goes on at its last velocity)",
             crashfmu_repr(m->table->t[m->table->n - 1], end));
    return m->note;
}

int model_get_real(const void *model, unsigned int vr, double *value) {
    const MeasuredPulse *m = (const MeasuredPulse *)model;
    int i = parameter_index(vr);
    if (i >= 0) { *value = m->p[i]; return 0; }
    if (vr == VR_time) { *value = m->time; return 0; }
    if (vr != VR_x && vr != VR_v && vr != VR_a && vr != VR_crush) return 1;
    double x, v, a;
    motion(m, m->time, &x, &v, &a);
    if (m->exchange && vr != VR_a) {  /* the solver's states */
        *value = vr == VR_v ? m->v : m->x;
        return 0;
    }
    *value = vr == VR_a ? a : vr == VR_v ? v : x;  /* (crush is x) */
    return 0;
}

int model_set_real(void *model, unsigned int vr, double value, int initialized,
                   char *why, size_t size) {
    MeasuredPulse *m = (MeasuredPulse *)model;
    if (crashfmu_set_parameter(m->p, vr, value, initialized, why, size)) return 1;
    m->v = m->p[PARAM_speed];  /* the start state follows the speed until initialised */
    return 0;
}

/* ------------------------------------------------------------------ Model Exchange
 * The record in continuous time, for an importer's own solver (README, "Model
 * Exchange"): the states x, v; der(x) = v, der(v) = scale a(t), a(t) the record's
 * straight pieces. Each sample time is a time event: a(t) has a kink there (and a step
 * to 0 at the record's end), so the solver stops on it and integrates each piece, a
 * straight line in t, on its own. There is no state event, so no indicator. */

void model_get_states(const void *model, double states[]) {
    const MeasuredPulse *m = (const MeasuredPulse *)model;
    states[0] = m->x;
    states[1] = m->v;
}

void model_set_states(void *model, const double states[]) {
    MeasuredPulse *m = (MeasuredPulse *)model;
    m->x = states[0];
    m->v = states[1];
}

/* The scales of x and v: the travel at the impact speed over the record, and that
 * speed; 1 where either is 0 (a record that starts at rest). */
void model_nominals(const void *model, double nominals[]) {
    const MeasuredPulse *m = (const MeasuredPulse *)model;
    double speed = m->p[PARAM_speed];
    double travel = m->table != NULL ? speed * m->table->t[m->table->n - 1] : 0.0;
    nominals[0] = travel > 0.0 && isfinite(travel) ? travel : 1.0;
    nominals[1] = speed > 0.0 ? speed : 1.0;
}

/* No input can be refused; what is, as the other models refuse theirs (CrashPulse's
 * F_ext), is a derivative that is no finite number: before initialisation checks them,
 * a speed (the start of v, so der(x)) or a scale (der(v) = scale a(t)) set can take one
 * out of floating-point range. Why, in the words of that check (model_initialize). */
int model_derivatives(const void *model, double derivatives[], char *why, size_t size) {
    const MeasuredPulse *m = (const MeasuredPulse *)model;
    double a = 0.0, gv = 0.0, gx = 0.0;
    if (m->table != NULL) integrals(m->table, m->time, &a, &gv, &gx);
    const double der[2] = {m->v, m->p[PARAM_scale] * a};
    static const char *const NAMES[2] = {"der(x)", "der(v)"}, *const UNITS[2] = {"m/s",
                                                                                 "m/s2"};
    static const int CAUSES[2] = {PARAM_speed, PARAM_scale};
    for (int i = 0; i < 2; i++) {
        if (isfinite(der[i])) continue;
        char value[40], cause[400];
        int k = CAUSES[i];
        if (!crashfmu_check_parameters(&PARAMETERS[k], 1, &m->p[k], cause, sizeof cause)
            && !(m->table != NULL && check_scaled(m, cause, sizeof cause)))
            snprintf(cause, sizeof cause, "the model cannot represent it");
        snprintf(why, size, "%s = %s %s is not a finite number: %s", NAMES[i],
                 crashfmu_repr(der[i], value), UNITS[i], cause);
        return 1;
    }
    derivatives[0] = der[0];
    derivatives[1] = der[1];
    return 0;
}

void model_event_indicators(const void *model, double indicators[]) {
    (void)model; (void)indicators;  /* none */
}

/* Nothing changes at a sample time but the piece of a(t), which the time selects. */
int model_event_update(void *model, int *changed, char *why, size_t size) {
    (void)model; (void)why; (void)size;
    *changed = 0;
    return 0;
}

void model_refresh(void *model, double time) {
    MeasuredPulse *m = (MeasuredPulse *)model;
    m->exchange = 1;
    m->time = time;
}

/* The first sample time after the present time (the record's end included: a steps to
 * 0 there); none past the end. A sample within 1e-9 of the present time (relative) is
 * taken as reached: a host lands on a time event to its own rounding (fmpy takes times
 * within 1e-9 of each other as one), and handed the same sample again, a hair ahead, its
 * solver cannot start a step that short (CVode: "tout too close to t0"). */
int model_next_time_event(const void *model, double *time) {
    const MeasuredPulse *m = (const MeasuredPulse *)model;
    const Table *tb = m->table;
    double now = m->time + 1e-9 * fabs(m->time);
    if (tb == NULL || !(now < tb->t[tb->n - 1])) return 0;
    if (now < tb->t[0]) { *time = tb->t[0]; return 1; }
    size_t lo = 0, hi = tb->n - 1;  /* t[lo] <= now < t[hi] */
    while (hi - lo > 1) {
        size_t mid = lo + (hi - lo) / 2;
        if (tb->t[mid] <= now) lo = mid; else hi = mid;
    }
    *time = tb->t[hi];
    return 1;
}

int model_get_integer(const void *model, unsigned int vr, int *value) {
    (void)model; (void)vr; (void)value;
    return 1;
}

/* ------------------------------------------------------------------ the table file */

void model_free_data(void *data) {
    Table *tb = (Table *)data;
    if (tb == NULL) return;
    free(tb->t);
    free(tb);
}

void model_bind_data(void *model, const void *data) {
    ((MeasuredPulse *)model)->table = (const Table *)data;
}

/* The values' checks of _check_table in measured_pulse.py, in its words. */
static int check_values(const Table *tb, const double starts[2], char *why, size_t size) {
    char one[40], two[40];
    for (size_t i = 0; i < tb->n; i++) {
        if (!isfinite(tb->t[i]) || !isfinite(tb->a[i])) {
            snprintf(why, size, TABLE_RESOURCE ": the pulse table's sample %zu is (t = %s s, "
                     "a = %s m/s2): times and accelerations must be finite numbers", i,
                     crashfmu_repr(tb->t[i], one), crashfmu_repr(tb->a[i], two));
            return 1;
        }
        if (i == 0 && tb->t[0] != 0.0) {
            snprintf(why, size, TABLE_RESOURCE ": the pulse table starts at t = %s s: it "
                     "must start at t = 0 (impact)", crashfmu_repr(tb->t[0], one));
            return 1;
        }
        if (i > 0 && !(tb->t[i] > tb->t[i - 1])) {
            snprintf(why, size, TABLE_RESOURCE ": the pulse table's time goes from %s s to "
                     "%s s at sample %zu: it must increase strictly",
                     crashfmu_repr(tb->t[i - 1], one), crashfmu_repr(tb->t[i], two), i);
            return 1;
        }
    }
    /* The test's speed and mass (NaN: not stated), which the build made the starts. */
    const int index[2] = {PARAM_speed, PARAM_mass};
    for (int k = 0; k < 2; k++) {
        if (isnan(starts[k])) continue;
        char inner[400];
        if (crashfmu_check_parameters(&PARAMETERS[index[k]], 1, &starts[k], inner,
                                      sizeof inner)) {
            snprintf(why, size, TABLE_RESOURCE ": %s", inner);
            return 1;
        }
    }
    return 0;
}

int model_load_data(const char *folder, void **data, char *why, size_t size) {
    *data = NULL;
    size_t n = 0;
    unsigned char *bytes = crashfmu_read_table(folder, &TABLE_FORMAT, &n, why, size);
    if (bytes == NULL) return 1;
    Table *tb = calloc(1, sizeof *tb);
    double *values = malloc(4u * n * sizeof *values);
    if (tb == NULL || values == NULL) {
        free(bytes); free(tb); free(values);
        snprintf(why, size, "the pulse table " TABLE_RESOURCE " cannot be read (out of "
                 "memory)");
        return 1;
    }
    tb->n = n;
    tb->t = values;
    tb->a = values + n;
    tb->gain_v = values + 2u * n;
    tb->gain_x = values + 3u * n;
    for (size_t i = 0; i < tb->n; i++) {
        tb->t[i] = crashfmu_le_double(bytes + TABLE_FORMAT.header_bytes + 8u * i);
        tb->a[i] = crashfmu_le_double(bytes + TABLE_FORMAT.header_bytes + 8u * (tb->n + i));
    }
    const double starts[2] = {crashfmu_le_double(bytes + 16), crashfmu_le_double(bytes + 24)};
    free(bytes);
    if (check_values(tb, starts, why, size)) {
        model_free_data(tb);
        return 1;
    }
    /* The integrals at the samples, summed as PulseTable does (the same order of
     * operations, so both builds give the same numbers). */
    tb->gain_v[0] = tb->gain_x[0] = 0.0;
    for (size_t i = 0; i + 1 < tb->n; i++) {
        double h = tb->t[i + 1] - tb->t[i];
        tb->gain_x[i + 1] = tb->gain_x[i] + tb->gain_v[i] * h
                            + h * h * (2.0 * tb->a[i] + tb->a[i + 1]) / 6.0;
        tb->gain_v[i + 1] = tb->gain_v[i] + h * (tb->a[i] + tb->a[i + 1]) / 2.0;
        /* As _check_finite: finite samples whose slope or integrals overflow would give
         * inf and NaN for x, v or a. */
        double slope = (tb->a[i + 1] - tb->a[i]) / h;
        if (!isfinite(slope) || !isfinite(tb->gain_v[i + 1]) || !isfinite(tb->gain_x[i + 1])) {
            char t0[40], t1[40], a0[40], a1[40];
            snprintf(why, size, TABLE_RESOURCE ": the pulse table overflows between samples "
                     "%zu and %zu (t = %s to %s s, a = %s to %s m/s2): its slope and "
                     "integrals must be finite numbers", i, i + 1,
                     crashfmu_repr(tb->t[i], t0), crashfmu_repr(tb->t[i + 1], t1),
                     crashfmu_repr(tb->a[i], a0), crashfmu_repr(tb->a[i + 1], a1));
            model_free_data(tb);
            return 1;
        }
    }
    *data = tb;
    return 0;
}

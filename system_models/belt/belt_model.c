/* Belt in C: the seat belt of crashfmu.model.belt, ported: slack, stiffness and damping,
 * a pretensioner and a load limiter. The tension is the law on the present inputs (a
 * direct feedthrough); doStep commits the limiter's payout for the inputs at the step's
 * start and moves the belt's clock on. */

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "crashfmu_model.h"
#include "belt_variables.h"

typedef struct {
    double p[N_PARAMETERS];  /* slack, stiffness, damping, load_limit, fire_time, pretension */
    double x_vehicle, v_vehicle, x_occupant, v_occupant;  /* inputs */
    double payout, time;                                  /* state */
} Belt;

size_t model_size(void) { return sizeof(Belt); }

void model_defaults(void *model) {
    Belt *m = (Belt *)model;
    memset(m, 0, sizeof *m);
    for (int i = 0; i < N_PARAMETERS; i++) m->p[i] = PARAMETERS[i].start;
}

int model_initialize(void *model, char *why, size_t size) {
    Belt *m = (Belt *)model;
    if (crashfmu_check_parameters(PARAMETERS, N_PARAMETERS, m->p, why, size)) return 1;
    m->payout = 0.0; m->time = 0.0;
    return 0;
}

static double free_length(const Belt *m, double time) {
    double fired = time >= m->p[PARAM_fire_time] ? m->p[PARAM_pretension] : 0.0;
    return m->p[PARAM_slack] - fired + m->payout;
}

/* The law without the limiter's cap [N], >= 0. */
static double tension(const Belt *m, double excursion, double rate, double time) {
    double stretch = excursion - free_length(m, time);
    if (!(stretch > 0.0)) return 0.0;
    double force = m->p[PARAM_stiffness] * stretch + m->p[PARAM_damping] * rate;
    return force > 0.0 ? force : 0.0;
}

static double force(const Belt *m) {
    double f = tension(m, m->x_occupant - m->x_vehicle, m->v_occupant - m->v_vehicle,
                       m->time);
    return f > m->p[PARAM_load_limit] ? m->p[PARAM_load_limit] : f;
}

int model_do_step(void *model, double h, char *why, size_t size) {
    Belt *m = (Belt *)model;
    char number[40];
    double excursion = m->x_occupant - m->x_vehicle, rate = m->v_occupant - m->v_vehicle;
    if (!isfinite(excursion)) {
        snprintf(why, size, "excursion = %s m is not allowed: excursion must be a finite "
                 "number", crashfmu_repr(excursion, number));
        return 1;
    }
    if (!isfinite(rate)) {
        snprintf(why, size, "excursion rate = %s m/s is not allowed: excursion rate must be "
                 "a finite number", crashfmu_repr(rate, number));
        return 1;
    }
    double excess = tension(m, excursion, rate, m->time) - m->p[PARAM_load_limit];
    if (excess > 0.0) m->payout += excess / m->p[PARAM_stiffness];
    m->time += h;
    return 0;
}

int model_get_real(const void *model, unsigned int vr, double *value) {
    const Belt *m = (const Belt *)model;
    int i = parameter_index(vr);
    if (i >= 0) { *value = m->p[i]; return 0; }
    switch (vr) {
    case VR_x_vehicle: *value = m->x_vehicle; return 0;
    case VR_v_vehicle: *value = m->v_vehicle; return 0;
    case VR_x_occupant: *value = m->x_occupant; return 0;
    case VR_v_occupant: *value = m->v_occupant; return 0;
    case VR_F: *value = force(m); return 0;
    case VR_excursion: *value = m->x_occupant - m->x_vehicle; return 0;
    case VR_payout: *value = m->payout; return 0;
    case VR_time: *value = m->time; return 0;
    default: return 1;
    }
}

int model_set_real(void *model, unsigned int vr, double value, int initialized,
                   char *why, size_t size) {
    Belt *m = (Belt *)model;
    switch (vr) {
    case VR_x_vehicle: m->x_vehicle = value; return 0;
    case VR_v_vehicle: m->v_vehicle = value; return 0;
    case VR_x_occupant: m->x_occupant = value; return 0;
    case VR_v_occupant: m->v_occupant = value; return 0;
    default: return crashfmu_set_parameter(m->p, vr, value, initialized, why, size);
    }
}

int model_get_integer(const void *model, unsigned int vr, int *value) {
    (void)model; (void)vr; (void)value;
    return 1;
}

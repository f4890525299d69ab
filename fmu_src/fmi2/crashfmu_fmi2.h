/* The shared FMI 2.0 co-simulation layer of crashfmu's native FMUs, and what each model
 * file gives it. One model per FMU; the layer keeps the FMI state machine, the logging,
 * the FMU state and its serialisation. */

#ifndef CRASHFMU_FMI2_H
#define CRASHFMU_FMI2_H

#include <stddef.h>

/* Implemented by each model file. Functions that can refuse return 0 for success and 1
 * for a refusal, with the reason written into why (size bytes). */
size_t model_size(void);
void model_defaults(void *model);
int model_initialize(void *model, char *why, size_t size);
int model_do_step(void *model, double h, char *why, size_t size);  /* h > 0, finite */
int model_get_real(const void *model, unsigned int vr, double *value);
int model_set_real(void *model, unsigned int vr, double value, int initialized,
                   char *why, size_t size);
int model_get_integer(const void *model, unsigned int vr, int *value);

/* One model parameter as the parameter table gives it (crashfmu.model.parameters and the
 * models' own tables); each model's generated header holds the table of its own. */
typedef struct {
    const char *name, *unit, *description;
    double start, low, high;
    int low_open, high_open;
} ParameterSpec;

/* Given by the layer: refuse the first value outside its range, in the words of the
 * Python build ("mass = -1.0 kg is not allowed: mass (...) must be a finite number in
 * (0, inf) kg"). */
int crashfmu_check_parameters(const ParameterSpec *spec, int n, const double *values,
                              char *why, size_t size);

/* Given by the layer: set a parameter by value reference into the model's table-ordered
 * array (index from the generated parameter_index), refused once initialised. */
int crashfmu_set_parameter_at(double *values, int index, unsigned int vr, double value,
                              int initialized, const char *name, char *why, size_t size);

/* Given by the layer: a number written as Python's repr writes it (the shortest digits
 * that read back the same, "0.0" not "0"), so that both builds say the same in messages. */
const char *crashfmu_repr(double value, char text[40]);

#endif

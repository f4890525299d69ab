/* What every model file of crashfmu's native FMUs is given, whichever FMI layer (2.0 or
 * 3.0) it is built with: the range check of its parameters, setting a parameter, and
 * numbers written as the Python build writes them, so that both builds say the same. */

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "crashfmu_model.h"  /* the model interface */

const char *crashfmu_repr(double value, char text[40]) {
    if (isnan(value)) return strcpy(text, "nan");
    if (isinf(value)) return strcpy(text, value > 0 ? "inf" : "-inf");
    if (value == 0.0) return strcpy(text, signbit(value) ? "-0.0" : "0.0");
    int digits = 1;  /* the fewest significant digits that read back the same value */
    for (; digits < 17; digits++) {
        snprintf(text, 40, "%.*e", digits - 1, value);
        if (strtod(text, NULL) == value) break;
    }
    snprintf(text, 40, "%.*e", digits - 1, value);
    int exponent = atoi(strchr(text, 'e') + 1);
    if (exponent < -4 || exponent >= 16) {  /* Python's repr: 1e+16, 1.5e-05 */
        snprintf(text, 40, "%.*g", digits, value);
        return text;
    }
    int decimals = digits - 1 - exponent;
    snprintf(text, 40, "%.*f", decimals > 0 ? decimals : 0, value);
    if (strchr(text, '.') == NULL) strcat(text, ".0");
    return text;
}

static const char *bound(double value, char text[40]) {
    if (isinf(value)) return value > 0 ? "inf" : "-inf";
    snprintf(text, 40, "%g", value);
    return text;
}

int crashfmu_check_parameters(const ParameterSpec *spec, int n, const double *values,
                              char *why, size_t size) {
    for (int i = 0; i < n; i++) {
        const ParameterSpec *p = &spec[i];
        double v = values[i];
        int above = p->low_open ? v > p->low : v >= p->low;
        int below = p->high_open ? v < p->high : v <= p->high;
        if (isfinite(v) && above && below) continue;
        char number[40], low[40], high[40];
        const char *unit = strcmp(p->unit, "1") == 0 ? "" : p->unit;
        snprintf(why, size, "%s = %s%s%s is not allowed: %s (%s) must be a finite number in "
                 "%c%s, %s%c%s%s", p->name, crashfmu_repr(v, number), *unit ? " " : "", unit,
                 p->name, p->description, p->low_open ? '(' : '[', bound(p->low, low),
                 bound(p->high, high), p->high_open ? ')' : ']', *unit ? " " : "", unit);
        return 1;
    }
    return 0;
}

int crashfmu_set_parameter_at(double *values, int index, unsigned int vr, double value,
                              int initialized, const char *name, char *why, size_t size) {
    char number[40];
    if (index < 0) {
        /* The layer's message names the model. */
        snprintf(why, size, "value reference %u is no parameter or input that can be set",
                 vr);
        return 1;
    }
    if (initialized) {
        snprintf(why, size, "%s is a fixed parameter and cannot change after "
                 "initialisation; %s = %s was ignored", name, name,
                 crashfmu_repr(value, number));
        return 1;
    }
    values[index] = value;
    return 0;
}

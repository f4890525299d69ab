/* The shared FMI 2.0 co-simulation layer of crashfmu's native FMUs.
 *
 * It checks the calling sequence, hands variables to the model by value reference, saves
 * and restores the FMU state (a copy of the model), serialises it with a header that names
 * the model, and reports every refusal through the host's logger with fmi2Error. Nothing
 * here aborts or exits: a wrong call gets an error status and a message, never a crash. */

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "crashfmu_fmi2.h"
#include "model_identity.h"  /* MODEL_NAME, MODEL_GUID: generated with the model description */

typedef enum { STARTED, INITIALIZING, RUNNING, TERMINATED, BROKEN } Phase;

typedef struct {
    fmi2CallbackFunctions cb;
    char name[128];
    int logging;
    Phase phase;
    void *model;
} Instance;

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
        snprintf(why, size, "value reference %u is no parameter or input of %s that can be "
                 "set", vr, MODEL_NAME);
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

static const char MAGIC[8] = {'c', 'r', 'a', 's', 'h', 'f', 'm', 'u'};

static void log_message(Instance *in, fmi2Status status, const char *category,
                        const char *format, ...) {
    if (in == NULL || in->cb.logger == NULL) return;
    if (status == fmi2OK && !in->logging) return;
    char text[1024], escaped[2048];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    /* The text goes out as the format string itself, with any '%' doubled: hosts that
     * format it (with printf) and hosts that show it as it is both read the message. */
    size_t j = 0;
    for (size_t i = 0; text[i] != '\0' && j + 2 < sizeof escaped; i++) {
        escaped[j++] = text[i];
        if (text[i] == '%') escaped[j++] = '%';
    }
    escaped[j] = '\0';
    in->cb.logger(in->cb.componentEnvironment, in->name, status, category, escaped);
}

static fmi2Status refuse(Instance *in, const char *function, const char *why) {
    log_message(in, fmi2Error, "logStatusError", "%s: %s refused: %s", MODEL_NAME, function,
                why);
    return fmi2Error;
}

static int allowed(Instance *in, const char *function, int phases) {
    if (in == NULL) return 0;
    if (phases & (1 << in->phase)) return 1;
    static const char *names[] = {"instantiated", "initialisation mode", "running",
                                  "terminated", "refused"};
    log_message(in, fmi2Error, "logStatusError", "%s: %s is not allowed while the instance "
                "is %s", MODEL_NAME, function, names[in->phase]);
    return 0;
}

#define IN(c) ((Instance *)(c))
#define ANY ((1 << STARTED) | (1 << INITIALIZING) | (1 << RUNNING) | (1 << TERMINATED) | \
             (1 << BROKEN))
#define SETUP ((1 << STARTED) | (1 << INITIALIZING))

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories; (void)categories;
    if (c == NULL) return fmi2Error;
    IN(c)->logging = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String guid,
                              fmi2String resourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)resourceLocation; (void)visible;
    Instance probe;
    memset(&probe, 0, sizeof probe);
    if (functions != NULL) probe.cb = *functions;
    snprintf(probe.name, sizeof probe.name, "%s", instanceName ? instanceName : "?");
    if (fmuType != fmi2CoSimulation) {
        log_message(&probe, fmi2Error, "logStatusError", "%s is a co-simulation FMU only",
                    MODEL_NAME);
        return NULL;
    }
    if (guid == NULL || strcmp(guid, MODEL_GUID) != 0) {
        log_message(&probe, fmi2Error, "logStatusError", "%s: the GUID %s is not this FMU's "
                    "(%s): the model description and the binary do not belong together",
                    MODEL_NAME, guid ? guid : "(none)", MODEL_GUID);
        return NULL;
    }
    Instance *in = calloc(1, sizeof *in);
    if (in == NULL) return NULL;
    *in = probe;
    in->logging = loggingOn;
    in->model = calloc(1, model_size());
    if (in->model == NULL) { free(in); return NULL; }
    model_defaults(in->model);
    in->phase = STARTED;
    return in;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c == NULL) return;
    free(IN(c)->model);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!allowed(IN(c), "fmi2SetupExperiment", 1 << STARTED)) return fmi2Error;
    if (startTime != 0.0)
        log_message(IN(c), fmi2Warning, "logStatusWarning", "%s counts time from first "
                    "contact; the start time %g s is taken as that moment", MODEL_NAME,
                    startTime);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    if (!allowed(IN(c), "fmi2EnterInitializationMode", 1 << STARTED)) return fmi2Error;
    IN(c)->phase = INITIALIZING;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *in = IN(c);
    if (!allowed(in, "fmi2ExitInitializationMode", 1 << INITIALIZING)) return fmi2Error;
    char why[768];
    if (model_initialize(in->model, why, sizeof why)) {
        in->phase = BROKEN;
        log_message(in, fmi2Error, "logStatusError", "%s refused its parameters: %s",
                    MODEL_NAME, why);
        return fmi2Error;
    }
    in->phase = RUNNING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    if (!allowed(IN(c), "fmi2Terminate", (1 << RUNNING) | (1 << BROKEN))) return fmi2Error;
    IN(c)->phase = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    if (!allowed(IN(c), "fmi2Reset", ANY)) return fmi2Error;
    model_defaults(IN(c)->model);
    IN(c)->phase = STARTED;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    if (!allowed(IN(c), "fmi2GetReal", ANY)) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) return refuse(IN(c), "fmi2GetReal", "NULL");
    for (size_t i = 0; i < nvr; i++)
        if (model_get_real(IN(c)->model, vr[i], &value[i])) {
            char why[96];
            snprintf(why, sizeof why, "%s has no Real variable with value reference %u",
                     MODEL_NAME, vr[i]);
            return refuse(IN(c), "fmi2GetReal", why);
        }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    if (!allowed(IN(c), "fmi2GetInteger", ANY)) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL))
        return refuse(IN(c), "fmi2GetInteger", "NULL");
    for (size_t i = 0; i < nvr; i++) {
        int v;
        if (model_get_integer(IN(c)->model, vr[i], &v)) {
            char why[96];
            snprintf(why, sizeof why, "%s has no Integer variable with value reference %u",
                     MODEL_NAME, vr[i]);
            return refuse(IN(c), "fmi2GetInteger", why);
        }
        value[i] = v;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    (void)vr; (void)value;
    if (!allowed(IN(c), "fmi2GetBoolean", ANY)) return fmi2Error;
    return nvr == 0 ? fmi2OK : refuse(IN(c), "fmi2GetBoolean", "the model has no Boolean");
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)vr; (void)value;
    if (!allowed(IN(c), "fmi2GetString", ANY)) return fmi2Error;
    return nvr == 0 ? fmi2OK : refuse(IN(c), "fmi2GetString", "the model has no String");
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    Instance *in = IN(c);
    if (!allowed(in, "fmi2SetReal", SETUP | (1 << RUNNING))) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) return refuse(in, "fmi2SetReal", "NULL");
    for (size_t i = 0; i < nvr; i++) {
        char why[256];
        if (model_set_real(in->model, vr[i], value[i], in->phase == RUNNING, why, sizeof why))
            return refuse(in, "fmi2SetReal", why);
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    (void)vr; (void)value;
    if (!allowed(IN(c), "fmi2SetInteger", SETUP | (1 << RUNNING))) return fmi2Error;
    return nvr == 0 ? fmi2OK : refuse(IN(c), "fmi2SetInteger", "no Integer can be set");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)vr; (void)value;
    if (!allowed(IN(c), "fmi2SetBoolean", ANY)) return fmi2Error;
    return nvr == 0 ? fmi2OK : refuse(IN(c), "fmi2SetBoolean", "the model has no Boolean");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)vr; (void)value;
    if (!allowed(IN(c), "fmi2SetString", ANY)) return fmi2Error;
    return nvr == 0 ? fmi2OK : refuse(IN(c), "fmi2SetString", "the model has no String");
}

/* The FMU state: the model's struct and the instance's phase, copied. */
typedef struct { Phase phase; } Header;

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *in = IN(c);
    if (!allowed(in, "fmi2GetFMUstate", ANY) || state == NULL) return fmi2Error;
    char *copy = *state != NULL ? (char *)*state
                                : calloc(1, sizeof(Header) + model_size());
    if (copy == NULL) return refuse(in, "fmi2GetFMUstate", "out of memory");
    ((Header *)copy)->phase = in->phase;
    memcpy(copy + sizeof(Header), in->model, model_size());
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    Instance *in = IN(c);
    if (!allowed(in, "fmi2SetFMUstate", ANY)) return fmi2Error;
    if (state == NULL) return refuse(in, "fmi2SetFMUstate", "no state was given");
    in->phase = ((Header *)state)->phase;
    memcpy(in->model, (char *)state + sizeof(Header), model_size());
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)c;
    if (state != NULL) { free(*state); *state = NULL; }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)state;
    if (!allowed(IN(c), "fmi2SerializedFMUstateSize", ANY) || size == NULL) return fmi2Error;
    *size = sizeof MAGIC + sizeof(size_t) + sizeof(Header) + model_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size) {
    size_t body = sizeof(Header) + model_size(), need = sizeof MAGIC + sizeof(size_t) + body;
    if (!allowed(IN(c), "fmi2SerializeFMUstate", ANY)) return fmi2Error;
    if (state == NULL || bytes == NULL || size < need)
        return refuse(IN(c), "fmi2SerializeFMUstate", "no state, or too small a buffer");
    memcpy(bytes, MAGIC, sizeof MAGIC);
    memcpy(bytes + sizeof MAGIC, &body, sizeof body);
    memcpy(bytes + sizeof MAGIC + sizeof body, state, body);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state) {
    size_t body = sizeof(Header) + model_size(), need = sizeof MAGIC + sizeof(size_t) + body;
    size_t stated = 0;
    if (!allowed(IN(c), "fmi2DeSerializeFMUstate", ANY) || state == NULL) return fmi2Error;
    if (bytes != NULL && size == need) memcpy(&stated, bytes + sizeof MAGIC, sizeof stated);
    if (bytes == NULL || size != need || memcmp(bytes, MAGIC, sizeof MAGIC) != 0
        || stated != body)
        return refuse(IN(c), "fmi2DeSerializeFMUstate",
                      "these bytes are not a serialised state of this model");
    char *copy = calloc(1, body);
    if (copy == NULL) return refuse(IN(c), "fmi2DeSerializeFMUstate", "out of memory");
    memcpy(copy, bytes + sizeof MAGIC + sizeof stated, body);
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                        size_t nu, const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return refuse(IN(c), "fmi2GetDirectionalDerivative", "not provided");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return refuse(IN(c), "fmi2SetRealInputDerivatives", "inputs are held constant per step");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return refuse(IN(c), "fmi2GetRealOutputDerivatives", "not provided");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *in = IN(c);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(in, "fmi2DoStep", 1 << RUNNING)) return fmi2Error;
    char why[512], number[40];
    if (!(communicationStepSize > 0.0 && isfinite(communicationStepSize))) {
        log_message(in, fmi2Error, "logStatusError", "%s refused the step at t = %.17g s: "
                    "step size = %s s is not allowed: the communication step must be a "
                    "finite number > 0 s; the state is unchanged", MODEL_NAME,
                    currentCommunicationPoint, crashfmu_repr(communicationStepSize, number));
        return fmi2Error;
    }
    if (model_do_step(in->model, communicationStepSize, why, sizeof why)) {
        log_message(in, fmi2Error, "logStatusError", "%s refused the step at t = %.17g s: "
                    "%s; the state is unchanged", MODEL_NAME, currentCommunicationPoint,
                    why);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return refuse(IN(c), "fmi2CancelStep", "steps are never asynchronous");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    return refuse(IN(c), "fmi2GetStatus", "steps are never asynchronous");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    (void)s; (void)value;
    return refuse(IN(c), "fmi2GetRealStatus", "steps are never asynchronous");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return refuse(IN(c), "fmi2GetIntegerStatus", "steps are never asynchronous");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s; (void)value;
    return refuse(IN(c), "fmi2GetBooleanStatus", "steps are never asynchronous");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return refuse(IN(c), "fmi2GetStringStatus", "steps are never asynchronous");
}

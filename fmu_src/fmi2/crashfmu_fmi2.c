/* The FMI 2.0 co-simulation adapter of crashfmu's native FMUs, over the FMI core
 * (fmu_src/core/: the instance, its logging, the step and the FMU state in one format).
 *
 * It maps each fmi2 call onto the core: it checks the calling sequence against one table
 * (CALL_TABLE below: the states in which FMI 2.0 lets a host call each function, as masks
 * of FMI 2.0's states, onto which the core's states map), hands variables to the model by
 * value reference, and words every refusal for the host's logger with fmi2Error. Nothing
 * here aborts or exits: a wrong call gets an error status and a message, never a crash.
 * After an fmi2Error the instance is in the error state, as FMI 2.0 says: values can
 * still be read, a saved state restored, the instance reset or freed. */

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "crashfmu_core.h"

/* The states of FMI 2.0 (State), and the model's name, GUID and settable variables
 * (MODEL_NAME, MODEL_GUID, SETTABLE, N_SETTABLE), defined in the generated
 * model_identity.c. */
#include "crashfmu_fmi2_identity.h"

#define ANY_INSTANCE_STATE (INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE | \
                            STEP_IN_PROGRESS | STEP_FAILED | STEP_CANCELED | TERMINATED | \
                            ERROR_STATE | FATAL)
#define STATE_SAVING (INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE | STEP_FAILED | \
                      STEP_CANCELED | TERMINATED | ERROR_STATE)
#define READING (INITIALIZATION_MODE | STEP_COMPLETE | STEP_FAILED | STEP_CANCELED | \
                 TERMINATED | ERROR_STATE)

/* THE call table: for each function, the states in which it may be called (FMI 2.0.4,
 * the co-simulation calling sequence). A call in any other state is refused with
 * fmi2Error. One entry a line: tests/test_conformance.py reads this table from the FMU's
 * sources and calls every function in every state the layer can reach. */
#define CALL_TABLE(X) \
    X(GetTypesPlatform, START_AND_END | ANY_INSTANCE_STATE) \
    X(GetVersion, START_AND_END | ANY_INSTANCE_STATE) \
    X(SetDebugLogging, ANY_INSTANCE_STATE & ~FATAL) \
    X(Instantiate, START_AND_END) \
    X(FreeInstance, STATE_SAVING) \
    X(SetupExperiment, INSTANTIATED) \
    X(EnterInitializationMode, INSTANTIATED) \
    X(ExitInitializationMode, INITIALIZATION_MODE) \
    X(Terminate, STEP_COMPLETE | STEP_FAILED) \
    X(Reset, STATE_SAVING) \
    X(GetReal, READING) \
    X(GetInteger, READING) \
    X(GetBoolean, READING) \
    X(GetString, READING) \
    X(SetReal, INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE) \
    X(SetInteger, INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE) \
    X(SetBoolean, INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE) \
    X(SetString, INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE) \
    X(GetFMUstate, STATE_SAVING) \
    X(SetFMUstate, STATE_SAVING) \
    X(FreeFMUstate, STATE_SAVING) \
    X(SerializedFMUstateSize, STATE_SAVING) \
    X(SerializeFMUstate, STATE_SAVING) \
    X(DeSerializeFMUstate, STATE_SAVING) \
    X(GetDirectionalDerivative, READING) \
    X(SetRealInputDerivatives, INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE) \
    X(GetRealOutputDerivatives, STEP_COMPLETE | STEP_FAILED | STEP_CANCELED | TERMINATED | \
                                ERROR_STATE) \
    X(DoStep, STEP_COMPLETE) \
    X(CancelStep, STEP_IN_PROGRESS) \
    X(GetStatus, STEP_COMPLETE | STEP_IN_PROGRESS | STEP_FAILED | TERMINATED) \
    X(GetRealStatus, STEP_COMPLETE | STEP_IN_PROGRESS | STEP_FAILED | TERMINATED) \
    X(GetIntegerStatus, STEP_COMPLETE | STEP_IN_PROGRESS | STEP_FAILED | TERMINATED) \
    X(GetBooleanStatus, STEP_COMPLETE | STEP_IN_PROGRESS | STEP_FAILED | TERMINATED) \
    X(GetStringStatus, STEP_COMPLETE | STEP_IN_PROGRESS | STEP_FAILED | TERMINATED)

#define AS_INDEX(function, states) CALL_##function,
enum { CALL_TABLE(AS_INDEX) N_CALLS };
#define AS_ENTRY(function, states) {"fmi2" #function, (states)},
static const struct { const char *name; int states; } CALLS[N_CALLS] = {
    CALL_TABLE(AS_ENTRY)
};

/* An FMI 2.0 instance: the core's, and the host's callbacks. */
typedef struct {
    CoreInstance *core;
    fmi2CallbackFunctions cb;
} Instance;

/* The core's states as FMI 2.0's (stepComplete is the core's Step Mode). */
static State fmi2_state(const Instance *in) {
    static const State STATES[CORE_N_STATES] = {INSTANTIATED, INITIALIZATION_MODE,
                                                STEP_COMPLETE, TERMINATED, ERROR_STATE};
    return STATES[in->core->state];
}

static const fmi2Status STATUS[] = {fmi2OK, fmi2Warning, fmi2Discard, fmi2Error};

/* To the host's logger: the text goes out as the format string itself, with any '%'
 * doubled, so that hosts that format it (with printf) and hosts that show it as it is
 * both read the message. */
static void send_to_host(const fmi2CallbackFunctions *cb, const char *name,
                         fmi2Status status, const char *category, const char *text) {
    if (cb == NULL || cb->logger == NULL) return;
    char escaped[2400];
    size_t j = 0;
    for (size_t i = 0; text[i] != '\0' && j + 2 < sizeof escaped; i++) {
        escaped[j++] = text[i];
        if (text[i] == '%') escaped[j++] = '%';
    }
    escaped[j] = '\0';
    cb->logger(cb->componentEnvironment, name, status, category, escaped);
}

static void log_fmi2(void *environment, const char *name, CoreStatus status,
                     const char *category, const char *text) {
    send_to_host(&((const Instance *)environment)->cb, name, STATUS[status], category, text);
}

/* Every fmi2Error goes through here: the message, then the error state (FMI 2.0: after
 * fmi2Error the simulation cannot go on with this instance, short of restoring a state
 * saved before, fmi2Reset or fmi2FreeInstance). */
static fmi2Status fail(Instance *in, const char *format, ...) {
    if (in == NULL) return fmi2Error;
    char text[1024];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    core_log(in->core, CORE_ERROR_STATUS, CORE_BY_STATUS, "%s", text);
    in->core->state = CORE_ERROR;
    return fmi2Error;
}

static fmi2Status refuse(Instance *in, int call, const char *why) {
    return fail(in, "%s: %s refused: %s", MODEL_NAME, CALLS[call].name, why);
}

static const char *state_name(State state) {
    switch (state) {
    case INSTANTIATED: return "instantiated";
    case INITIALIZATION_MODE: return "in initialisation mode";
    case STEP_COMPLETE: return "running (step complete)";
    case STEP_IN_PROGRESS: return "in a step";
    case STEP_FAILED: return "after a failed step";
    case STEP_CANCELED: return "after a cancelled step";
    case TERMINATED: return "terminated";
    case ERROR_STATE: return "in the error state after a refusal (reset or free it)";
    case FATAL: return "in the fatal state";
    default: return "not instantiated";
    }
}

/* The one check of the calling sequence: may this function be called now? */
static int allowed(Instance *in, int call) {
    if (in == NULL) return 0;
    if (CALLS[call].states & (int)fmi2_state(in)) return 1;
    fail(in, "%s: %s is not allowed while the instance is %s", MODEL_NAME, CALLS[call].name,
         state_name(fmi2_state(in)));
    return 0;
}

#define IN(c) ((Instance *)(c))
#define CHECK_STATE(c, function) \
    if (!allowed(IN(c), CALL_##function)) return fmi2Error

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *in = IN(c);
    CHECK_STATE(c, SetDebugLogging);
    if (nCategories > 0 && categories == NULL)
        return refuse(in, CALL_SetDebugLogging, "no categories were given (NULL)");
    char why[512];
    if (core_set_logging(in->core, loggingOn != fmi2False, nCategories, categories,
                         MODEL_NAME, why, sizeof why))
        return refuse(in, CALL_SetDebugLogging, why);
    return fmi2OK;
}

/* The resources folder as a path, from the file:// URI FMI 2.0 gives (file:///a/b,
 * file://localhost/a/b, file:/a/b; %XX decoded; file:///C:/x is C:/x). NULL for none, or a
 * URI of another scheme or one too long (the model then says it has no resources). */
static const char *resources_path(const char *uri, char *path, size_t size) {
    if (uri == NULL || strncmp(uri, "file:", 5) != 0) return NULL;
    const char *p = uri + 5;
    if (strncmp(p, "//", 2) == 0) {
        p += 2;
        if (strncmp(p, "localhost", 9) == 0) p += 9;
        if (*p != '/') return NULL;  /* a host of another machine */
    }
#ifdef _WIN32
    if (p[0] == '/' && p[1] != '\0' && p[2] == ':') p++;  /* /C:/... is C:/... */
#endif
    size_t n = 0;
    for (; *p != '\0'; p++) {
        int c = (unsigned char)*p;
        if (c == '%' && p[1] != '\0' && p[2] != '\0') {
            char hex[3] = {p[1], p[2], '\0'};
            char *end;
            long value = strtol(hex, &end, 16);
            if (*end != '\0' || value <= 0) return NULL;  /* no %00: no path cut short */
            c = (int)value;
            p += 2;
        }
        if (n + 1 >= size) return NULL;
        path[n++] = (char)c;
    }
    path[n] = '\0';
    return path;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String guid,
                              fmi2String resourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)visible;
    const char *name = instanceName ? instanceName : "?";
    char why[512];
    if (fmuType != fmi2CoSimulation) {
        snprintf(why, sizeof why, "%s is a co-simulation FMU only", MODEL_NAME);
        send_to_host(functions, name, fmi2Error, "logStatusError", why);
        return NULL;
    }
    if (guid == NULL || strcmp(guid, MODEL_GUID) != 0) {
        snprintf(why, sizeof why, "%s: the GUID %s is not this FMU's (%s): the model "
                 "description and the binary do not belong together", MODEL_NAME,
                 guid ? guid : "(none)", MODEL_GUID);
        send_to_host(functions, name, fmi2Error, "logStatusError", why);
        return NULL;
    }
    Instance *in = calloc(1, sizeof *in);
    if (in == NULL) return NULL;
    if (functions != NULL) in->cb = *functions;
    /* No early return in FMI 2.0: a step always reaches its end. */
    char folder[4096];
    in->core = core_instantiate(name, log_fmi2, in, loggingOn != fmi2False, NULL,
                                resources_path(resourceLocation, folder, sizeof folder));
    if (in->core == NULL) { free(in); return NULL; }
    return in;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c == NULL || !allowed(IN(c), CALL_FreeInstance)) return;
    core_free(IN(c)->core);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    CHECK_STATE(c, SetupExperiment);
    if (core_start_time(IN(c)->core, startTime, MODEL_NAME))
        return refuse(IN(c), CALL_SetupExperiment, "the start time must be a finite number");
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK_STATE(c, EnterInitializationMode);
    IN(c)->core->state = CORE_INITIALIZATION_MODE;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *in = IN(c);
    CHECK_STATE(c, ExitInitializationMode);
    char why[768];
    if (core_exit_initialization(in->core, why, sizeof why))
        return fail(in, "%s refused its parameters: %s", MODEL_NAME, why);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK_STATE(c, Terminate);
    IN(c)->core->state = CORE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK_STATE(c, Reset);
    core_reset(IN(c)->core);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    CHECK_STATE(c, GetReal);
    if (nvr > 0 && (vr == NULL || value == NULL))
        return refuse(IN(c), CALL_GetReal, "NULL");
    for (size_t i = 0; i < nvr; i++)
        if (model_get_real(IN(c)->core->model, vr[i], &value[i])) {
            char why[96];
            snprintf(why, sizeof why, "%s has no Real variable with value reference %u",
                     MODEL_NAME, vr[i]);
            return refuse(IN(c), CALL_GetReal, why);
        }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    CHECK_STATE(c, GetInteger);
    if (nvr > 0 && (vr == NULL || value == NULL))
        return refuse(IN(c), CALL_GetInteger, "NULL");
    for (size_t i = 0; i < nvr; i++) {
        int v;
        if (model_get_integer(IN(c)->core->model, vr[i], &v)) {
            char why[96];
            snprintf(why, sizeof why, "%s has no Integer variable with value reference %u",
                     MODEL_NAME, vr[i]);
            return refuse(IN(c), CALL_GetInteger, why);
        }
        value[i] = v;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    (void)vr; (void)value;
    CHECK_STATE(c, GetBoolean);
    return nvr == 0 ? fmi2OK : refuse(IN(c), CALL_GetBoolean, "the model has no Boolean");
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)vr; (void)value;
    CHECK_STATE(c, GetString);
    return nvr == 0 ? fmi2OK : refuse(IN(c), CALL_GetString, "the model has no String");
}

/* May the host set this variable now (FMI 2.0's rules, by causality, variability and
 * initial, generated into SETTABLE)? The reason goes into why when not. */
static int settable(const Instance *in, unsigned int vr, int integer, char *why,
                    size_t size) {
    for (int i = 0; i < N_SETTABLE; i++)
        if (SETTABLE[i].vr == vr && SETTABLE[i].integer == integer) {
            if (SETTABLE[i].settable & (int)fmi2_state(in)) return 1;
            snprintf(why, size, "the variable with value reference %u cannot be set while "
                     "the instance is %s (FMI 2.0 lets a host set a fixed parameter before "
                     "and during initialisation, an input at any time)", vr,
                     state_name(fmi2_state(in)));
            return 0;
        }
    snprintf(why, size, "%s has no %s variable with value reference %u that a host may set "
             "(only parameters and inputs)", MODEL_NAME, integer ? "Integer" : "Real", vr);
    return 0;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    Instance *in = IN(c);
    CHECK_STATE(c, SetReal);
    if (nvr > 0 && (vr == NULL || value == NULL)) return refuse(in, CALL_SetReal, "NULL");
    for (size_t i = 0; i < nvr; i++) {
        char why[384];
        if (!settable(in, vr[i], 0, why, sizeof why)
            || model_set_real(in->core->model, vr[i], value[i],
                              in->core->state == CORE_STEP_MODE, why,
                              sizeof why))
            return refuse(in, CALL_SetReal, why);
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    Instance *in = IN(c);
    (void)value;
    CHECK_STATE(c, SetInteger);
    if (nvr > 0 && vr == NULL) return refuse(in, CALL_SetInteger, "NULL");
    for (size_t i = 0; i < nvr; i++) {
        char why[384];
        if (!settable(in, vr[i], 1, why, sizeof why))
            return refuse(in, CALL_SetInteger, why);
        return refuse(in, CALL_SetInteger, "the model takes no Integer");  /* none does */
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)vr; (void)value;
    CHECK_STATE(c, SetBoolean);
    return nvr == 0 ? fmi2OK : refuse(IN(c), CALL_SetBoolean, "the model has no Boolean");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)vr; (void)value;
    CHECK_STATE(c, SetString);
    return nvr == 0 ? fmi2OK : refuse(IN(c), CALL_SetString, "the model has no String");
}

/* The FMU state, in the core's one format (crashfmu_core.h): the instance's state and
 * time, the build's GUID and a copy of the model; serialised with a checksum. */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *in = IN(c);
    CHECK_STATE(c, GetFMUstate);
    if (state == NULL) return refuse(in, CALL_GetFMUstate, "NULL");
    char *copy = *state != NULL ? (char *)*state : calloc(1, core_state_size());
    if (copy == NULL) return refuse(in, CALL_GetFMUstate, "out of memory");
    core_save_state(in->core, MODEL_GUID, copy);
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    Instance *in = IN(c);
    CHECK_STATE(c, SetFMUstate);
    if (state == NULL) return refuse(in, CALL_SetFMUstate, "no state was given");
    char why[256];
    if (core_restore_state(in->core, MODEL_GUID, state, why, sizeof why))
        return refuse(in, CALL_SetFMUstate, why);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    CHECK_STATE(c, FreeFMUstate);
    if (state != NULL) { free(*state); *state = NULL; }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)state;
    CHECK_STATE(c, SerializedFMUstateSize);
    if (size == NULL) return refuse(IN(c), CALL_SerializedFMUstateSize, "NULL");
    *size = core_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size) {
    CHECK_STATE(c, SerializeFMUstate);
    if (state == NULL || bytes == NULL || size < core_serialized_size())
        return refuse(IN(c), CALL_SerializeFMUstate, "no state, or too small a buffer");
    core_serialize(state, (unsigned char *)bytes);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state) {
    CHECK_STATE(c, DeSerializeFMUstate);
    if (state == NULL) return refuse(IN(c), CALL_DeSerializeFMUstate, "NULL");
    /* A state the host passes in is reused (FMI 2.0: *FMUstate may be a state to
     * overwrite); only NULL gets a new one, freed again if the bytes are refused. */
    char *copy = *state != NULL ? (char *)*state : calloc(1, core_state_size());
    if (copy == NULL) return refuse(IN(c), CALL_DeSerializeFMUstate, "out of memory");
    char why[256];
    if (core_deserialize((const unsigned char *)bytes, size, MODEL_GUID, copy, why,
                         sizeof why)) {
        if (copy != *state) free(copy);
        return refuse(IN(c), CALL_DeSerializeFMUstate, why);
    }
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                        size_t nu, const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    CHECK_STATE(c, GetDirectionalDerivative);
    return refuse(IN(c), CALL_GetDirectionalDerivative,
                  "not provided (providesDirectionalDerivative is false)");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    CHECK_STATE(c, SetRealInputDerivatives);
    return refuse(IN(c), CALL_SetRealInputDerivatives,
                  "inputs are held constant per step (canInterpolateInputs is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    CHECK_STATE(c, GetRealOutputDerivatives);
    return refuse(IN(c), CALL_GetRealOutputDerivatives,
                  "not provided (maxOutputDerivativeOrder is 0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *in = IN(c);
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_STATE(c, DoStep);
    char why[512], number[40];
    double used;
    switch (core_do_step(in->core, currentCommunicationPoint, communicationStepSize, &used,
                         why, sizeof why)) {
    case CORE_STEP_BAD_SIZE:
        return fail(in, "%s refused the step at t = %.17g s: step size = %s s is not "
                    "allowed: the communication step must be a finite number > 0 s",
                    MODEL_NAME, currentCommunicationPoint,
                    crashfmu_repr(communicationStepSize, number));
    case CORE_STEP_OFF_CLOCK:
        return fail(in, "%s refused the step at t = %.17g s: the instance is at t = %.17g s; "
                    "a step starts where the last one ended (restore a saved FMU state to "
                    "go back)", MODEL_NAME, currentCommunicationPoint, in->core->time);
    case CORE_STEP_MODEL_REFUSED:
        return fail(in, "%s refused the step at t = %.17g s: %s; the state is unchanged",
                    MODEL_NAME, currentCommunicationPoint, why);
    default:
        return fmi2OK;
    }
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    CHECK_STATE(c, CancelStep);
    return refuse(IN(c), CALL_CancelStep, "steps are never asynchronous");
}

/* No status is ever pending or kept (steps are synchronous and never discarded), so each
 * of these says so with fmi2Discard, as FMI 2.0 asks of a status that is not available. */
static fmi2Status no_status(Instance *in, int call) {
    core_log(in->core, CORE_DISCARD, CORE_BY_STATUS, "%s: %s: no such status is available "
             "(steps are synchronous and never discarded)", MODEL_NAME, CALLS[call].name);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    CHECK_STATE(c, GetStatus);
    return no_status(IN(c), CALL_GetStatus);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    (void)s; (void)value;
    CHECK_STATE(c, GetRealStatus);
    return no_status(IN(c), CALL_GetRealStatus);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    CHECK_STATE(c, GetIntegerStatus);
    return no_status(IN(c), CALL_GetIntegerStatus);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s; (void)value;
    CHECK_STATE(c, GetBooleanStatus);
    return no_status(IN(c), CALL_GetBooleanStatus);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    CHECK_STATE(c, GetStringStatus);
    return no_status(IN(c), CALL_GetStringStatus);
}

/* The FMI 3.0 co-simulation adapter of crashfmu's native FMUs, over the FMI core
 * (fmu_src/core/: the instance, its logging, the step with early return and the FMU state
 * in one format), beside the FMI 2.0 adapter over the same core.
 *
 * Co-Simulation only: no Event Mode, no intermediate update, no clocks, no derivatives.
 * Every function of an interface not offered answers fmi3Error with a message (or NULL,
 * for the other kinds of instantiation). Where the importer allows it (earlyReturnAllowed)
 * and the model tells its events (MODEL_STEP_TO_EVENT), fmi3DoStep returns early at the
 * first change of contact, with lastSuccessfulTime at the event. The calling sequence is
 * checked against one table of the states each function is allowed in (the core's
 * states); an error moves the instance to its error state, from which fmi3SetFMUState,
 * fmi3Reset and fmi3FreeInstance lead out. Nothing here aborts or exits. */

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "crashfmu_core.h"   /* the FMI core and the model interface */
#include "crashfmu_fmi3_identity.h"  /* MODEL_NAME, MODEL_TOKEN, VR_TIME, MODEL_STEP_TO_EVENT:
                                       * defined in the generated model_identity.c */

/* ------------------------------------------------------------------ the state machine */

/* The core's states (crashfmu_core.h) are FMI 3.0's Co-Simulation states. */
static const char *const STATE_NAMES[CORE_N_STATES] = {
    "instantiated", "in Initialization Mode", "in Step Mode", "terminated",
    "in its error state (after an error: fmi3SetFMUState, fmi3Reset or fmi3FreeInstance "
    "lead on)"};

#define IN_(s) (1u << (s))
#define EVERY (IN_(CORE_INSTANTIATED) | IN_(CORE_INITIALIZATION_MODE) | IN_(CORE_STEP_MODE) | \
               IN_(CORE_TERMINATED) | IN_(CORE_ERROR))
#define AFTER_START (IN_(CORE_INITIALIZATION_MODE) | IN_(CORE_STEP_MODE) | IN_(CORE_TERMINATED) | \
                     IN_(CORE_ERROR))
#define SETTABLE (IN_(CORE_INSTANTIATED) | IN_(CORE_INITIALIZATION_MODE) | IN_(CORE_STEP_MODE))

/* The FMI 3.0 Co-Simulation state machine, for the functions this FMU offers: the states
 * each may be called in. Values are read in every state after instantiation (after an
 * error too, to see what went wrong); parameters and inputs are set before and during
 * initialisation, inputs also in Step Mode (the model refuses a fixed parameter there);
 * the FMU state can be saved and restored in every state. */
typedef enum {
    CALL_SetDebugLogging, CALL_EnterInitializationMode, CALL_ExitInitializationMode,
    CALL_Terminate, CALL_Reset, CALL_Get, CALL_Set, CALL_GetFMUState, CALL_SetFMUState,
    CALL_FreeFMUState, CALL_SerializedFMUStateSize, CALL_SerializeFMUState,
    CALL_DeserializeFMUState, CALL_DoStep, N_CALLS
} Call;

static const unsigned ALLOWED_STATES[N_CALLS] = {
    [CALL_SetDebugLogging] = EVERY,
    [CALL_EnterInitializationMode] = IN_(CORE_INSTANTIATED),
    [CALL_ExitInitializationMode] = IN_(CORE_INITIALIZATION_MODE),
    [CALL_Terminate] = IN_(CORE_STEP_MODE),
    [CALL_Reset] = EVERY,
    [CALL_Get] = AFTER_START,
    [CALL_Set] = SETTABLE,
    [CALL_GetFMUState] = EVERY,
    [CALL_SetFMUState] = EVERY,
    [CALL_FreeFMUState] = EVERY,
    [CALL_SerializedFMUStateSize] = EVERY,
    [CALL_SerializeFMUState] = EVERY,
    [CALL_DeserializeFMUState] = EVERY,
    [CALL_DoStep] = IN_(CORE_STEP_MODE),
};

/* ------------------------------------------------------------------ the instance */

/* An FMI 3.0 instance: the core's, and the host's logger. */
typedef struct {
    CoreInstance *core;
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log;
} Instance;

#define IN(instance) ((Instance *)(instance))

static const fmi3Status STATUS[] = {fmi3OK, fmi3Warning, fmi3Discard, fmi3Error};

static void log_fmi3(void *environment, const char *name, CoreStatus status,
                     const char *category, const char *text) {
    const Instance *in = environment;
    (void)name;  /* FMI 3.0's logger has no instance name: the messages carry it */
    if (in->log != NULL) in->log(in->environment, STATUS[status], category, text);
}

#define log_message(in, status, category, ...) \
    core_log((in)->core, (CoreStatus)(status), (category), __VA_ARGS__)

static fmi3Status fail(Instance *in, const char *function, const char *why) {
    log_message(in, fmi3Error, LOG_STATUS_ERROR, "%s (%s): %s refused: %s", MODEL_NAME,
                in->core->name, function, why);
    in->core->state = CORE_ERROR;
    return fmi3Error;
}

/* Whether the instance may make this call now; a call out of turn is an error. */
static int allowed(Instance *in, Call call, const char *function) {
    if (in == NULL) return 0;
    if (ALLOWED_STATES[call] & IN_(in->core->state)) return 1;
    char why[256];
    snprintf(why, sizeof why, "not allowed while the instance is %s",
             STATE_NAMES[in->core->state]);
    fail(in, function, why);
    return 0;
}

/* The functions of the interfaces this FMU does not offer. */
static fmi3Status not_offered(fmi3Instance instance, const char *function, const char *why) {
    Instance *in = IN(instance);
    if (in == NULL) return fmi3Error;
    char text[256];
    snprintf(text, sizeof text, "%s does not offer it: %s", MODEL_NAME, why);
    log_message(in, fmi3Error, LOG_STATUS_ERROR, "%s (%s): %s refused: %s", MODEL_NAME,
                in->core->name, function, text);
    return fmi3Error;  /* the instance stays as it was: nothing was attempted */
}

#define NO_EVENT_MODE "it is a Co-Simulation FMU without Event Mode (hasEventMode=false)"
#define NO_MODEL_EXCHANGE "it is a Co-Simulation FMU only, not Model Exchange"
#define NO_CLOCKS "it has no clocks and no Scheduled Execution"

/* ------------------------------------------------------------------ the entry points */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                               size_t nCategories, const fmi3String categories[]) {
    Instance *in = IN(instance);
    if (!allowed(in, CALL_SetDebugLogging, "fmi3SetDebugLogging")) return fmi3Error;
    if (nCategories > 0 && categories == NULL)
        return fail(in, "fmi3SetDebugLogging", "categories is NULL");
    char why[512];
    if (core_set_logging(in->core, loggingOn ? 1 : 0, nCategories, categories, MODEL_NAME,
                         why, sizeof why))
        return fail(in, "fmi3SetDebugLogging", why);
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage != NULL) {
        char text[256];
        snprintf(text, sizeof text, "%s (%s): fmi3InstantiateModelExchange refused: %s is "
                 "a Co-Simulation FMU only; use fmi3InstantiateCoSimulation", MODEL_NAME,
                 instanceName ? instanceName : "?", MODEL_NAME);
        logMessage(instanceEnvironment, fmi3Error, "logStatusError", text);
    }
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(
        fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
        fmi3Boolean visible, fmi3Boolean loggingOn,
        fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
        fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lockPreemption,
        fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage != NULL) {
        char text[256];
        snprintf(text, sizeof text, "%s (%s): fmi3InstantiateScheduledExecution refused: "
                 "%s is a Co-Simulation FMU only; use fmi3InstantiateCoSimulation",
                 MODEL_NAME, instanceName ? instanceName : "?", MODEL_NAME);
        logMessage(instanceEnvironment, fmi3Error, "logStatusError", text);
    }
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(
        fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
        fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
        fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
        size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
        fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)visible; (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    const char *name = instanceName ? instanceName : "?";
    const char *why = NULL;
    char text[512];
    if (instantiationToken == NULL || strcmp(instantiationToken, MODEL_TOKEN) != 0) {
        snprintf(text, sizeof text, "the instantiationToken %s is not this FMU's (%s): the "
                 "model description and the binary do not belong together",
                 instantiationToken ? instantiationToken : "(none)", MODEL_TOKEN);
        why = text;
    } else if (eventModeUsed) {
        why = "eventModeUsed = fmi3True, but " NO_EVENT_MODE "; instantiate it with "
              "eventModeUsed = fmi3False";
    } else if (nRequiredIntermediateVariables > 0) {
        why = "requiredIntermediateVariables were given, but it provides no intermediate "
              "update (providesIntermediateUpdate=false); give none";
    }
    if (why != NULL) {
        if (logMessage != NULL) {
            char message[1024];
            snprintf(message, sizeof message, "%s (%s): fmi3InstantiateCoSimulation "
                     "refused: %s", MODEL_NAME, name, why);
            logMessage(instanceEnvironment, fmi3Error, "logStatusError", message);
        }
        return NULL;
    }
    Instance *in = calloc(1, sizeof *in);
    if (in == NULL) return NULL;
    in->environment = instanceEnvironment;
    in->log = logMessage;
    /* FMI 3.0 gives the resources folder as a path (with its trailing separator). */
    in->core = core_instantiate(name, log_fmi3, in, loggingOn ? 1 : 0, MODEL_STEP_TO_EVENT,
                                resourcePath);
    if (in->core == NULL) { free(in); return NULL; }
    in->core->early_return_allowed = earlyReturnAllowed ? 1 : 0;
    return in;
}

void fmi3FreeInstance(fmi3Instance instance) {
    if (instance == NULL) return;
    core_free(IN(instance)->core);
    free(instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Instance *in = IN(instance);
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!allowed(in, CALL_EnterInitializationMode, "fmi3EnterInitializationMode"))
        return fmi3Error;
    if (core_start_time(in->core, startTime, MODEL_NAME)) {
        char why[128], number[40];
        snprintf(why, sizeof why, "startTime = %s s is not allowed: it must be a finite "
                 "number", crashfmu_repr(startTime, number));
        return fail(in, "fmi3EnterInitializationMode", why);
    }
    in->core->state = CORE_INITIALIZATION_MODE;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Instance *in = IN(instance);
    if (!allowed(in, CALL_ExitInitializationMode, "fmi3ExitInitializationMode"))
        return fmi3Error;
    char why[700], text[768];
    if (core_exit_initialization(in->core, why, sizeof why)) {
        snprintf(text, sizeof text, "the parameters: %s", why);
        return fail(in, "fmi3ExitInitializationMode", text);
    }
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    return not_offered(instance, "fmi3EnterEventMode", NO_EVENT_MODE);
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    if (!allowed(IN(instance), CALL_Terminate, "fmi3Terminate")) return fmi3Error;
    IN(instance)->core->state = CORE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    Instance *in = IN(instance);
    if (!allowed(in, CALL_Reset, "fmi3Reset")) return fmi3Error;
    core_reset(in->core);
    return fmi3OK;
}

/* ------------------------------------------------------------------ values */

static int counts_agree(Instance *in, const char *function, const void *refs, size_t nvr,
                        const void *values, size_t nValues) {
    char why[160];
    if (nvr > 0 && (refs == NULL || values == NULL)) {
        snprintf(why, sizeof why, "valueReferences or values is NULL");
    } else if (nValues != nvr) {
        snprintf(why, sizeof why, "nValues = %zu for %zu value references: every variable "
                 "of %s is a scalar, so they must be equal", nValues, nvr, MODEL_NAME);
    } else {
        return 1;
    }
    fail(in, function, why);
    return 0;
}

static fmi3Status unknown_reference(Instance *in, const char *function, const char *type,
                                    fmi3ValueReference vr) {
    char why[160];
    snprintf(why, sizeof why, "%s has no %s variable with value reference %u", MODEL_NAME,
             type, (unsigned)vr);
    return fail(in, function, why);
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    Instance *in = IN(instance);
    if (!allowed(in, CALL_Get, "fmi3GetFloat64")
        || !counts_agree(in, "fmi3GetFloat64", valueReferences, nValueReferences, values,
                         nValues))
        return fmi3Error;
    for (size_t i = 0; i < nValueReferences; i++) {
        if (valueReferences[i] == VR_TIME) { values[i] = in->core->time; continue; }
        if (model_get_real(in->core->model, valueReferences[i], &values[i]))
            return unknown_reference(in, "fmi3GetFloat64", "Float64", valueReferences[i]);
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[],
                          size_t nValues) {
    Instance *in = IN(instance);
    if (!allowed(in, CALL_Set, "fmi3SetFloat64")
        || !counts_agree(in, "fmi3SetFloat64", valueReferences, nValueReferences, values,
                         nValues))
        return fmi3Error;
    for (size_t i = 0; i < nValueReferences; i++) {
        char why[256];
        if (valueReferences[i] == VR_TIME)
            return fail(in, "fmi3SetFloat64", "time is the independent variable: the FMU "
                        "keeps it (fmi3EnterInitializationMode sets its start, fmi3DoStep "
                        "moves it on)");
        if (model_set_real(in->core->model, valueReferences[i], values[i],
                           in->core->state == CORE_STEP_MODE, why, sizeof why))
            return fail(in, "fmi3SetFloat64", why);
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues) {
    Instance *in = IN(instance);
    if (!allowed(in, CALL_Get, "fmi3GetInt32")
        || !counts_agree(in, "fmi3GetInt32", valueReferences, nValueReferences, values,
                         nValues))
        return fmi3Error;
    for (size_t i = 0; i < nValueReferences; i++) {
        int value;
        if (model_get_integer(in->core->model, valueReferences[i], &value))
            return unknown_reference(in, "fmi3GetInt32", "Int32", valueReferences[i]);
        values[i] = value;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues) {
    Instance *in = IN(instance);
    if (!allowed(in, CALL_Set, "fmi3SetInt32")
        || !counts_agree(in, "fmi3SetInt32", valueReferences, nValueReferences, values,
                         nValues))
        return fmi3Error;
    if (nValueReferences == 0) return fmi3OK;
    char why[192];
    int dummy;
    if (model_get_integer(in->core->model, valueReferences[0], &dummy) == 0)
        snprintf(why, sizeof why, "value reference %u is an output of %s, computed by it: "
                 "it cannot be set", (unsigned)valueReferences[0], MODEL_NAME);
    else
        snprintf(why, sizeof why, "%s has no Int32 variable with value reference %u",
                 MODEL_NAME, (unsigned)valueReferences[0]);
    return fail(in, "fmi3SetInt32", why);
}

/* The variable types the model has none of: a call for no variable is answered OK, as
 * for any type; one that names a variable is an error. */
#define NO_VARIABLES_OF(Type, Function, Values)                                          \
    fmi3Status Function(fmi3Instance instance, const fmi3ValueReference valueReferences[],  \
                        size_t nValueReferences, Values, size_t nValues) {                 \
        Instance *in = IN(instance);                                                       \
        (void)values;                                                                      \
        int getting = strncmp(#Function, "fmi3Get", 7) == 0;                               \
        if (!allowed(in, getting ? CALL_Get : CALL_Set, #Function)                         \
            || !counts_agree(in, #Function, valueReferences, nValueReferences, values,     \
                             nValues))                                                     \
            return fmi3Error;                                                              \
        if (nValueReferences == 0) return fmi3OK;                                          \
        return unknown_reference(in, #Function, Type, valueReferences[0]);               \
    }

NO_VARIABLES_OF("Float32", fmi3GetFloat32, fmi3Float32 values[])
NO_VARIABLES_OF("Int8", fmi3GetInt8, fmi3Int8 values[])
NO_VARIABLES_OF("UInt8", fmi3GetUInt8, fmi3UInt8 values[])
NO_VARIABLES_OF("Int16", fmi3GetInt16, fmi3Int16 values[])
NO_VARIABLES_OF("UInt16", fmi3GetUInt16, fmi3UInt16 values[])
NO_VARIABLES_OF("UInt32", fmi3GetUInt32, fmi3UInt32 values[])
NO_VARIABLES_OF("Int64", fmi3GetInt64, fmi3Int64 values[])
NO_VARIABLES_OF("UInt64", fmi3GetUInt64, fmi3UInt64 values[])
NO_VARIABLES_OF("Boolean", fmi3GetBoolean, fmi3Boolean values[])
NO_VARIABLES_OF("String", fmi3GetString, fmi3String values[])
NO_VARIABLES_OF("Float32", fmi3SetFloat32, const fmi3Float32 values[])
NO_VARIABLES_OF("Int8", fmi3SetInt8, const fmi3Int8 values[])
NO_VARIABLES_OF("UInt8", fmi3SetUInt8, const fmi3UInt8 values[])
NO_VARIABLES_OF("Int16", fmi3SetInt16, const fmi3Int16 values[])
NO_VARIABLES_OF("UInt16", fmi3SetUInt16, const fmi3UInt16 values[])
NO_VARIABLES_OF("UInt32", fmi3SetUInt32, const fmi3UInt32 values[])
NO_VARIABLES_OF("Int64", fmi3SetInt64, const fmi3Int64 values[])
NO_VARIABLES_OF("UInt64", fmi3SetUInt64, const fmi3UInt64 values[])
NO_VARIABLES_OF("Boolean", fmi3SetBoolean, const fmi3Boolean values[])
NO_VARIABLES_OF("String", fmi3SetString, const fmi3String values[])

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                         size_t nValues) {
    Instance *in = IN(instance);
    (void)valueSizes;
    if (!allowed(in, CALL_Get, "fmi3GetBinary")
        || !counts_agree(in, "fmi3GetBinary", valueReferences, nValueReferences, values,
                         nValues))
        return fmi3Error;
    if (nValueReferences == 0) return fmi3OK;
    return unknown_reference(in, "fmi3GetBinary", "Binary", valueReferences[0]);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    Instance *in = IN(instance);
    (void)valueSizes;
    if (!allowed(in, CALL_Set, "fmi3SetBinary")
        || !counts_agree(in, "fmi3SetBinary", valueReferences, nValueReferences, values,
                         nValues))
        return fmi3Error;
    if (nValueReferences == 0) return fmi3OK;
    return unknown_reference(in, "fmi3SetBinary", "Binary", valueReferences[0]);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[]) {
    (void)valueReferences; (void)nValueReferences; (void)values;
    return not_offered(instance, "fmi3GetClock", NO_CLOCKS);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[]) {
    (void)valueReferences; (void)nValueReferences; (void)values;
    return not_offered(instance, "fmi3SetClock", NO_CLOCKS);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    return not_offered(instance, "fmi3GetNumberOfVariableDependencies",
                       "providesPerElementDependencies=false; the model description's "
                       "ModelStructure gives the dependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return not_offered(instance, "fmi3GetVariableDependencies",
                       "providesPerElementDependencies=false; the model description's "
                       "ModelStructure gives the dependencies");
}

/* ------------------------------------------------------------------ the FMU state */

/* The core's one format (crashfmu_core.h): the instance's state and time, the build's
 * instantiation token and a copy of the model; serialised with a checksum. */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    Instance *in = IN(instance);
    if (!allowed(in, CALL_GetFMUState, "fmi3GetFMUState")) return fmi3Error;
    if (FMUState == NULL) return fail(in, "fmi3GetFMUState", "FMUState is NULL");
    char *copy = *FMUState != NULL ? (char *)*FMUState : calloc(1, core_state_size());
    if (copy == NULL) return fail(in, "fmi3GetFMUState", "out of memory");
    core_save_state(in->core, MODEL_TOKEN, copy);
    *FMUState = copy;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    Instance *in = IN(instance);
    if (!allowed(in, CALL_SetFMUState, "fmi3SetFMUState")) return fmi3Error;
    if (FMUState == NULL) return fail(in, "fmi3SetFMUState", "no state was given (NULL)");
    char why[256];
    if (core_restore_state(in->core, MODEL_TOKEN, FMUState, why, sizeof why))
        return fail(in, "fmi3SetFMUState", why);
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    Instance *in = IN(instance);
    if (!allowed(in, CALL_FreeFMUState, "fmi3FreeFMUState")) return fmi3Error;
    if (FMUState != NULL) { free(*FMUState); *FMUState = NULL; }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState,
                                      size_t *size) {
    Instance *in = IN(instance);
    (void)FMUState;
    if (!allowed(in, CALL_SerializedFMUStateSize, "fmi3SerializedFMUStateSize"))
        return fmi3Error;
    if (size == NULL) return fail(in, "fmi3SerializedFMUStateSize", "size is NULL");
    *size = core_serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    Instance *in = IN(instance);
    if (!allowed(in, CALL_SerializeFMUState, "fmi3SerializeFMUState")) return fmi3Error;
    if (FMUState == NULL || serializedState == NULL || size < core_serialized_size())
        return fail(in, "fmi3SerializeFMUState", "no state, or too small a buffer (see "
                    "fmi3SerializedFMUStateSize)");
    core_serialize(FMUState, serializedState);
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    Instance *in = IN(instance);
    if (!allowed(in, CALL_DeserializeFMUState, "fmi3DeserializeFMUState")) return fmi3Error;
    if (FMUState == NULL) return fail(in, "fmi3DeserializeFMUState", "FMUState is NULL");
    char *copy = *FMUState != NULL ? (char *)*FMUState : calloc(1, core_state_size());
    if (copy == NULL) return fail(in, "fmi3DeserializeFMUState", "out of memory");
    char why[256];
    if (core_deserialize(serializedState, size, MODEL_TOKEN, copy, why, sizeof why)) {
        if (copy != *FMUState) free(copy);
        return fail(in, "fmi3DeserializeFMUState", why);
    }
    *FMUState = copy;
    return fmi3OK;
}

/* ------------------------------------------------------------------ stepping */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Instance *in = IN(instance);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(in, CALL_DoStep, "fmi3DoStep")) return fmi3Error;
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL
        || lastSuccessfulTime == NULL)
        return fail(in, "fmi3DoStep", "eventHandlingNeeded, terminateSimulation, "
                    "earlyReturn and lastSuccessfulTime must not be NULL");
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = in->core->time;
    char why[512], text[768], number[40];
    double t = currentCommunicationPoint, h = communicationStepSize, used;
    switch (core_do_step(in->core, t, h, &used, why, sizeof why)) {
    case CORE_STEP_BAD_SIZE:
        snprintf(text, sizeof text, "the step at t = %.17g s: step size = %s s is not "
                 "allowed: the communication step must be a finite number > 0 s", t,
                 crashfmu_repr(h, number));
        return fail(in, "fmi3DoStep", text);
    case CORE_STEP_OFF_CLOCK:
        snprintf(text, sizeof text, "the step at t = %.17g s: the FMU is at t = %.17g s; "
                 "a step starts where the last one ended (fmi3SetFMUState goes back)", t,
                 in->core->time);
        return fail(in, "fmi3DoStep", text);
    case CORE_STEP_MODEL_REFUSED:
        snprintf(text, sizeof text, "the step at t = %.17g s: %s; the model's state is as "
                 "it was before the step", t, why);
        return fail(in, "fmi3DoStep", text);
    default:
        break;
    }
    if (used < h) {
        *earlyReturn = fmi3True;
        log_message(in, fmi3OK, LOG_EVENTS, "%s (%s): contact changed at t = %.17g s: the "
                    "step of %g s from t = %.17g s returns early there", MODEL_NAME,
                    in->core->name, in->core->time, h, t);
    }
    *lastSuccessfulTime = in->core->time;
    return fmi3OK;
}

/* ------------------------------------------------------------------ not offered */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance,
                                        const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return not_offered(instance, "fmi3GetDirectionalDerivative",
                       "providesDirectionalDerivatives=false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance,
                                    const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns,
                                    const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return not_offered(instance, "fmi3GetAdjointDerivative",
                       "providesAdjointDerivatives=false");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return not_offered(instance, "fmi3EnterConfigurationMode",
                       "it has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return not_offered(instance, "fmi3ExitConfigurationMode",
                       "it has no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance,
                                  const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers;
    return not_offered(instance, "fmi3GetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance,
                                   const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    (void)qualifiers;
    return not_offered(instance, "fmi3GetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance,
                               const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return not_offered(instance, "fmi3GetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance,
                                const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return not_offered(instance, "fmi3GetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance,
                                  const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals;
    return not_offered(instance, "fmi3SetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance,
                                   const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return not_offered(instance, "fmi3SetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance,
                               const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return not_offered(instance, "fmi3SetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance,
                                const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return not_offered(instance, "fmi3SetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    return not_offered(instance, "fmi3EvaluateDiscreteStates", NO_CLOCKS);
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance,
                                    fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate; (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged; (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined; (void)nextEventTime;
    return not_offered(instance, "fmi3UpdateDiscreteStates", NO_EVENT_MODE);
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    return not_offered(instance, "fmi3EnterContinuousTimeMode", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return not_offered(instance, "fmi3CompletedIntegratorStep", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    return not_offered(instance, "fmi3SetTime", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance,
                                   const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    return not_offered(instance, "fmi3SetContinuousStates", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    (void)derivatives; (void)nContinuousStates;
    return not_offered(instance, "fmi3GetContinuousStateDerivatives", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) {
    (void)eventIndicators; (void)nEventIndicators;
    return not_offered(instance, "fmi3GetEventIndicators", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    return not_offered(instance, "fmi3GetContinuousStates", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    (void)nominals; (void)nContinuousStates;
    return not_offered(instance, "fmi3GetNominalsOfContinuousStates", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    (void)nEventIndicators;
    return not_offered(instance, "fmi3GetNumberOfEventIndicators", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    (void)nContinuousStates;
    return not_offered(instance, "fmi3GetNumberOfContinuousStates", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    return not_offered(instance, "fmi3EnterStepMode", NO_EVENT_MODE);
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance,
                                    const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    return not_offered(instance, "fmi3GetOutputDerivatives",
                       "maxOutputDerivativeOrder=0: outputs are given as values only");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    return not_offered(instance, "fmi3ActivateModelPartition", NO_CLOCKS);
}

/* What the FMI 2.0 adapter (crashfmu_fmi2.c) knows of its model beyond the model
 * interface: the model's name, its GUID, which variables a host may set in which states,
 * and the value reference of its first derivative variable (Model Exchange). They are
 * defined in model_identity.c, which the build generates with the model description;
 * declared here, they leave the adapter the same for every model, so a build compiles it
 * once per compiler and not once per model. */

#ifndef CRASHFMU_FMI2_IDENTITY_H
#define CRASHFMU_FMI2_IDENTITY_H

#include "crashfmu_model.h"  /* CRASHFMU_INTERNAL, and the prefix of source builds */

/* The states of an FMI 2.0 co-simulation instance (FMI 2.0.4 §4.2.4), as bits, and the
 * two of a Model Exchange instance that co-simulation has not (§3.2.3; the others are
 * shared). */
typedef enum {
    START_AND_END = 1 << 0,
    INSTANTIATED = 1 << 1,
    INITIALIZATION_MODE = 1 << 2,
    STEP_COMPLETE = 1 << 3,
    STEP_IN_PROGRESS = 1 << 4,  /* never reached: doStep is synchronous */
    STEP_FAILED = 1 << 5,       /* never reached: doStep never returns fmi2Discard */
    STEP_CANCELED = 1 << 6,     /* never reached, as STEP_IN_PROGRESS */
    TERMINATED = 1 << 7,
    ERROR_STATE = 1 << 8,
    FATAL = 1 << 9,             /* never reached: nothing here returns fmi2Fatal */
    EVENT_MODE = 1 << 10,       /* Model Exchange */
    CONTINUOUS_TIME_MODE = 1 << 11  /* Model Exchange */
} State;

/* A settable variable: its value reference, its type and the states in which FMI 2.0 lets
 * a host set it (from its causality, variability and initial). */
typedef struct {
    unsigned int vr;
    int integer;
    int settable;
} VariableAccess;

/* Under a source build's prefix, as the model interface's names (crashfmu_model.h). */
#ifdef CRASHFMU_NAME
#define crashfmu_model_name CRASHFMU_NAME(crashfmu_model_name)
#define crashfmu_model_guid CRASHFMU_NAME(crashfmu_model_guid)
#define crashfmu_n_settable CRASHFMU_NAME(crashfmu_n_settable)
#define crashfmu_settable CRASHFMU_NAME(crashfmu_settable)
#define crashfmu_first_derivative_vr CRASHFMU_NAME(crashfmu_first_derivative_vr)
#endif

CRASHFMU_INTERNAL extern const char crashfmu_model_name[];  /* "CrashPulse" */
CRASHFMU_INTERNAL extern const char crashfmu_model_guid[];  /* the description's guid */
CRASHFMU_INTERNAL extern const int crashfmu_n_settable;
CRASHFMU_INTERNAL extern const VariableAccess crashfmu_settable[];  /* n_settable rows */
/* der(x) of the first continuous state; the others follow it, one per state (0 for a
 * model with Co-Simulation only: it has none). */
CRASHFMU_INTERNAL extern const unsigned int crashfmu_first_derivative_vr;

#define MODEL_NAME crashfmu_model_name
#define MODEL_GUID crashfmu_model_guid
#define N_SETTABLE crashfmu_n_settable
#define SETTABLE crashfmu_settable
#define FIRST_DERIVATIVE_VR crashfmu_first_derivative_vr

#endif

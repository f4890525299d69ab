/* What the FMI 3.0 adapter (crashfmu_fmi3.c) knows of its model beyond the model
 * interface: the model's name, its instantiation token, the value references of its
 * independent variable and of its first derivative variable (Model Exchange), and its
 * stepper to the next event (NULL for a model without events). They are defined in
 * model_identity.c, which the build generates with the model description; declared here,
 * they leave the adapter the same for every model, so a build compiles it once per
 * compiler and not once per model. */

#ifndef CRASHFMU_FMI3_IDENTITY_H
#define CRASHFMU_FMI3_IDENTITY_H

#include "crashfmu_core.h"  /* CoreStepToEvent, CRASHFMU_INTERNAL, the source prefix */

/* Under a source build's prefix, as the model interface's names (crashfmu_model.h). */
#ifdef CRASHFMU_NAME
#define crashfmu_model_name CRASHFMU_NAME(crashfmu_model_name)
#define crashfmu_model_token CRASHFMU_NAME(crashfmu_model_token)
#define crashfmu_vr_time CRASHFMU_NAME(crashfmu_vr_time)
#define crashfmu_step_to_event CRASHFMU_NAME(crashfmu_step_to_event)
#define crashfmu_first_derivative_vr CRASHFMU_NAME(crashfmu_first_derivative_vr)
#endif

CRASHFMU_INTERNAL extern const char crashfmu_model_name[];   /* "CrashPulse" */
CRASHFMU_INTERNAL extern const char crashfmu_model_token[];  /* instantiationToken */
CRASHFMU_INTERNAL extern const unsigned int crashfmu_vr_time;
/* der(x) of the first continuous state; the others follow it, one per state, then the
 * event indicator variables, one per indicator (0 for a model with Co-Simulation only). */
CRASHFMU_INTERNAL extern const unsigned int crashfmu_first_derivative_vr;
/* model_do_step_to_event for a model with events (its registry entry's events=True),
 * with which fmi3DoStep returns early where the importer allows; NULL for the others. */
CRASHFMU_INTERNAL extern const CoreStepToEvent crashfmu_step_to_event;

#define MODEL_NAME crashfmu_model_name
#define MODEL_TOKEN crashfmu_model_token
#define VR_TIME crashfmu_vr_time
#define MODEL_STEP_TO_EVENT crashfmu_step_to_event
#define FIRST_DERIVATIVE_VR crashfmu_first_derivative_vr

#endif

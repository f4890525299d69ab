/* A minimal FMI 3.0 co-simulation host with no Python in it, for the tests.
 *
 *   fmi3_host LIBRARY TOKEN STEP STEPS EARLY OUT.csv FLOAT64S INT32S [VR=VALUE ...]
 *
 * loads LIBRARY (an FMU's binaries/x86_64-linux/<model>.so) with dlopen, runs the FMI 3.0
 * calling sequence (instantiate for co-simulation, initialisation with the VR=VALUE
 * Float64 parameters, STEPS steps to the communication points STEP, 2 STEP, ...,
 * terminate, free) and writes a row to OUT.csv after every fmi3DoStep: the time the FMU
 * reached, 1 if it returned early there (else 0), the Float64 outputs FLOAT64S and the
 * Int32 outputs INT32S (comma-separated value references). EARLY = 1 instantiates with
 * earlyReturnAllowed: a step that returns early is followed by one from the returned
 * time to the same communication point. Exit status 1 on any status but fmi3OK (or a
 * doStep's fmi3Warning: taken, with a warning logged for it), or on an
 * early return that was not allowed or does not lie inside its step. */

#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    (void)env;
    fprintf(stderr, "[%s] (status %d): %s\n", category, (int)status, message);
}

static void *need(void *library, const char *name) {
    void *f = dlsym(library, name);
    if (f == NULL) { fprintf(stderr, "missing %s\n", name); exit(1); }
    return f;
}

static size_t parse_refs(const char *text, fmi3ValueReference *refs, size_t max) {
    size_t n = 0;
    char *copy = strdup(text), *save = NULL;
    for (char *item = strtok_r(copy, ",", &save); item && n < max;
         item = strtok_r(NULL, ",", &save))
        if (*item) refs[n++] = (fmi3ValueReference)strtoul(item, NULL, 10);
    free(copy);
    return n;
}

#define CHECK(call) do { if ((call) != fmi3OK) { fprintf(stderr, "%s failed\n", #call); \
                         return 1; } } while (0)
#define CHECK_STEP(call) do { fmi3Status step_ = (call); if (step_ != fmi3OK && \
    step_ != fmi3Warning) { fprintf(stderr, "%s failed\n", #call); return 1; } } while (0)

int main(int argc, char **argv) {
    if (argc < 9) { fprintf(stderr, "usage: see the comment at the top\n"); return 2; }
    void *library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (library == NULL) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 1; }
    fmi3InstantiateCoSimulationTYPE *instantiate = need(library,
                                                        "fmi3InstantiateCoSimulation");
    fmi3EnterInitializationModeTYPE *enter = need(library, "fmi3EnterInitializationMode");
    fmi3ExitInitializationModeTYPE *leave = need(library, "fmi3ExitInitializationMode");
    fmi3SetFloat64TYPE *set_float64 = need(library, "fmi3SetFloat64");
    fmi3GetFloat64TYPE *get_float64 = need(library, "fmi3GetFloat64");
    fmi3GetInt32TYPE *get_int32 = need(library, "fmi3GetInt32");
    fmi3DoStepTYPE *do_step = need(library, "fmi3DoStep");
    fmi3TerminateTYPE *terminate = need(library, "fmi3Terminate");
    fmi3FreeInstanceTYPE *free_instance = need(library, "fmi3FreeInstance");

    double step = strtod(argv[3], NULL);
    long steps = strtol(argv[4], NULL, 10);
    int early_allowed = atoi(argv[5]) != 0;
    fmi3ValueReference floats[64], ints[64];
    size_t n_floats = parse_refs(argv[7], floats, 64), n_ints = parse_refs(argv[8], ints, 64);

    fmi3Instance fmu = instantiate("host", argv[2], NULL, fmi3False, fmi3False, fmi3False,
                                   early_allowed ? fmi3True : fmi3False, NULL, 0, NULL,
                                   logger, NULL);
    if (fmu == NULL) { fprintf(stderr, "fmi3InstantiateCoSimulation failed\n"); return 1; }
    CHECK(enter(fmu, fmi3False, 0.0, 0.0, fmi3False, 0.0));
    for (int i = 9; i < argc; i++) {
        char *equals = strchr(argv[i], '=');
        if (equals == NULL) { fprintf(stderr, "bad binding %s\n", argv[i]); return 2; }
        fmi3ValueReference vr = (fmi3ValueReference)strtoul(argv[i], NULL, 10);
        double value = strtod(equals + 1, NULL);
        CHECK(set_float64(fmu, &vr, 1, &value, 1));
    }
    CHECK(leave(fmu));

    FILE *out = fopen(argv[6], "w");
    if (out == NULL) { fprintf(stderr, "cannot write %s\n", argv[6]); return 1; }
    double time = 0.0, values[64];
    fmi3Int32 codes[64];
    for (long n = 1; n <= steps; n++) {
        double target = n * step;
        while (time < target) {
            fmi3Boolean event_needed, stop, early;
            fmi3Float64 reached;
            CHECK_STEP(do_step(fmu, time, target - time, fmi3True, &event_needed, &stop, &early,
                          &reached));
            if (early && !early_allowed) { fprintf(stderr, "early return not allowed\n");
                                           return 1; }
            if (early && !(reached > time && reached < target)) {
                fprintf(stderr, "early return to %.17g s outside the step (%.17g, %.17g)\n",
                        reached, time, target);
                return 1;
            }
            time = early ? reached : target;
            CHECK(get_float64(fmu, floats, n_floats, values, n_floats));
            CHECK(get_int32(fmu, ints, n_ints, codes, n_ints));
            fprintf(out, "%.17g,%d", time, early ? 1 : 0);
            for (size_t i = 0; i < n_floats; i++) fprintf(out, ",%.17g", values[i]);
            for (size_t i = 0; i < n_ints; i++) fprintf(out, ",%d", (int)codes[i]);
            fputc('\n', out);
        }
    }
    fclose(out);
    CHECK(terminate(fmu));
    free_instance(fmu);
    dlclose(library);
    return 0;
}

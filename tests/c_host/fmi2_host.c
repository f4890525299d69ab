/* A minimal FMI 2.0 co-simulation host with no Python in it, for the tests and benchmarks.
 *
 *   fmi2_host LIBRARY GUID STEP STEPS OUT.csv REALS INTEGERS [VR=VALUE ...]
 *
 * loads LIBRARY (an FMU's binaries/linux64/<model>.so with dlopen, or, built for Windows,
 * binaries/win64/<model>.dll with LoadLibrary), runs the FMI 2.0 calling sequence
 * (instantiate, setup, initialisation with the VR=VALUE parameters, STEPS fixed steps of
 * STEP seconds, terminate, free), and writes time and the outputs REALS and INTEGERS
 * (comma-separated value references) to OUT.csv after every step. With OUT.csv given as
 * "-time", it writes nothing and prints the nanoseconds per step (doStep, one getReal of
 * REALS, one getInteger of INTEGERS). Exit status 1 on any non-OK status, but for a
 * doStep's Warning: the step is taken, its warning logged (MeasuredPulse past its record).
 *
 * The same file builds with gcc on Linux and with mingw-w64 for Windows (run under wine in
 * the tests). */

#ifndef _WIN32
#define _POSIX_C_SOURCE 200809L
#include <time.h>
#endif
#include "fmi2_host_kit.h"  /* the library, its functions, the logger, the resources URI */

#ifdef _WIN32
static double now_ns(void) {
    LARGE_INTEGER count, frequency;
    QueryPerformanceCounter(&count);
    QueryPerformanceFrequency(&frequency);
    return (double)count.QuadPart * 1e9 / (double)frequency.QuadPart;
}
#else
static double now_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec * 1e9 + t.tv_nsec;
}
#endif

#define HOST "fmi2_host"

#define CHECK(call) do { if ((call) != fmi2OK) { fprintf(stderr, "%s failed\n", #call); \
                         return 1; } } while (0)
/* A step may return fmi2Warning: taken, with a warning logged for it. */
#define CHECK_STEP(call) do { fmi2Status step_ = (call); if (step_ != fmi2OK && \
    step_ != fmi2Warning) { fprintf(stderr, "%s failed\n", #call); return 1; } } while (0)

int main(int argc, char **argv) {
    if (argc < 8) { fprintf(stderr, "usage: see the comment at the top\n"); return 2; }
    Library library = open_library(argv[1]);
    if (library == NULL) { fprintf(stderr, "loading %s: %s\n", argv[1], load_error()); return 1; }
    fmi2InstantiateTYPE *instantiate = need(HOST, library, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = need(HOST, library, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = need(HOST, library, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *leave = need(HOST, library, "fmi2ExitInitializationMode");
    fmi2SetRealTYPE *set_real = need(HOST, library, "fmi2SetReal");
    fmi2GetRealTYPE *get_real = need(HOST, library, "fmi2GetReal");
    fmi2GetIntegerTYPE *get_integer = need(HOST, library, "fmi2GetInteger");
    fmi2DoStepTYPE *do_step = need(HOST, library, "fmi2DoStep");
    fmi2TerminateTYPE *terminate = need(HOST, library, "fmi2Terminate");
    fmi2FreeInstanceTYPE *free_instance = need(HOST, library, "fmi2FreeInstance");

    double h = strtod(argv[3], NULL);
    long steps = strtol(argv[4], NULL, 10);
    int timing = strcmp(argv[5], "-time") == 0;
    fmi2ValueReference reals[64], integers[16];
    size_t n_reals, n_integers;
    if (!parse_refs(HOST, argv[6], reals, 64, &n_reals)
        || !parse_refs(HOST, argv[7], integers, 16, &n_integers)) return 2;
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    char resources[4096];
    resources_uri(argv[1], resources, sizeof resources);
    fmi2Component c = instantiate("host", fmi2CoSimulation, argv[2], resources, &callbacks,
                                  fmi2False, fmi2False);
    if (c == NULL) { fprintf(stderr, "fmi2Instantiate failed\n"); return 1; }
    CHECK(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(enter(c));
    for (int i = 8; i < argc; i++) {
        fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
        double value = strtod(strchr(argv[i], '=') + 1, NULL);
        CHECK(set_real(c, &vr, 1, &value));
    }
    CHECK(leave(c));
    FILE *out = timing ? NULL : fopen(argv[5], "w");
    double values[64];
    fmi2Integer ints[16];
    double t0 = now_ns();
    for (long i = 0; i < steps; i++) {
        CHECK_STEP(do_step(c, i * h, h, fmi2True));
        CHECK(get_real(c, reals, n_reals, values));
        CHECK(get_integer(c, integers, n_integers, ints));
        if (out) {
            fprintf(out, "%.17g", (i + 1) * h);
            for (size_t k = 0; k < n_reals; k++) fprintf(out, ",%.17g", values[k]);
            for (size_t k = 0; k < n_integers; k++) fprintf(out, ",%d", (int)ints[k]);
            fprintf(out, "\n");
        }
    }
    double t1 = now_ns();
    if (timing) printf("%.3f\n", (t1 - t0) / steps);
    if (out) fclose(out);
    CHECK(terminate(c));
    free_instance(c);
    return 0;
}

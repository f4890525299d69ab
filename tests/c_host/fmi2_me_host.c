/* A minimal FMI 2.0 Model Exchange host with no Python in it, for the tests: the host's
 * own solver (explicit Euler) integrates the FMU's continuous states.
 *
 *   fmi2_me_host LIBRARY GUID NX NZ STEP STOP OUT.csv REALS INTEGERS [VR=VALUE ...]
 *
 * loads LIBRARY (an FMU's binaries/linux64/<model>.so with dlopen, or, built for Windows,
 * binaries/win64/<model>.dll with LoadLibrary), instantiates it as fmi2ModelExchange,
 * initialises it with the VR=VALUE Real start values, and integrates its NX continuous
 * states (with its NZ event indicators: both from its model description, as FMI 2.0 gives
 * them nowhere else; the FMU refuses a wrong count) from t = 0 to STOP
 * with explicit Euler steps of STEP seconds:
 *   - the initial event iteration: fmi2NewDiscreteStates until no new discrete states
 *     are needed, then fmi2EnterContinuousTimeMode;
 *   - each step: the states x and derivatives dx at t, x + (t_next - t) dx set at
 *     t_next, the event indicators read, fmi2SetTime(t_next), fmi2CompletedIntegratorStep;
 *   - a state event where an indicator changes sign within the step (from < 0 to >= 0,
 *     or from > 0 to <= 0), a time event where the step ends at the nextEventTime the
 *     FMU asked for (a step is shortened to end there), a step event where
 *     fmi2CompletedIntegratorStep asks for one: fmi2EnterEventMode, fmi2NewDiscreteStates
 *     until no new discrete states are needed (its nextEventTime kept for the next steps),
 *     fmi2EnterContinuousTimeMode, and the indicators read again (the event may change
 *     the law an indicator follows: the next sign change is counted from the new one);
 *   - terminateSimulation from either call ends the run there.
 * The grid, the step ends and the order of the calls within a step are those of fmpy's
 * ForwardEuler in simulate_fmu(fmi_type="ModelExchange", solver="Euler") (fmpy 0.3.32), so
 * the same FMU gives the same numbers in both: the step ends are start + n STEP, the
 * times compared as math.isclose compares them (relative 1e-9).
 *
 * OUT.csv gets a row "time,event,REALS...,INTEGERS..." (comma-separated value references)
 * at t = 0, after every step, and, for each event, one more just before the event update
 * (event = 1 there, else 0): the rows fmpy records with record_events=True. Prints
 * "state events N, time events N, step events N" on stdout at the end. Exit status 1 on
 * any status but fmi2OK (the rows written so far are kept), 2 on bad arguments.
 *
 * The same file builds with gcc on Linux and with mingw-w64 for Windows (run under wine in
 * the tests). */

#ifndef _WIN32
#define _POSIX_C_SOURCE 200809L
#endif
#include <math.h>

#include "fmi2_host_kit.h"  /* the library, its functions, the logger, the resources URI */

#define HOST "fmi2_me_host"

#define MAX_STATES 64
#define MAX_INDICATORS 64
#define MAX_OUTPUTS 64

static int count(const char *text, const char *what, size_t max, size_t *value) {
    char *end;
    unsigned long n = strtoul(text, &end, 10);
    if (end == text || *end != '\0' || n > max || text[0] == '-') {
        fprintf(stderr, "fmi2_me_host: %s = %s is not allowed: it must be a whole number from "
                "0 to %zu\n", what, text, max);
        return 0;
    }
    *value = (size_t)n;
    return 1;
}

static int positive_number(const char *text, const char *what, double *value) {
    char *end;
    *value = strtod(text, &end);
    if (end == text || *end != '\0' || !(*value > 0.0) || !isfinite(*value)) {
        fprintf(stderr, "fmi2_me_host: %s = %s is not allowed: it must be a finite number "
                "> 0 s\n", what, text);
        return 0;
    }
    return 1;
}

/* Python's math.isclose(a, b) with its defaults (relative 1e-9, absolute 0), as fmpy
 * compares its times. */
static int isclose(double a, double b) {
    if (a == b) return 1;
    if (isinf(a) || isinf(b)) return 0;
    double diff = fabs(b - a);
    return diff <= fabs(1e-9 * b) || diff <= fabs(1e-9 * a);
}

/* The loaded FMU's functions this host calls. */
typedef struct {
    fmi2Component c;
    fmi2GetRealTYPE *get_real;
    fmi2GetIntegerTYPE *get_integer;
    fmi2EnterEventModeTYPE *enter_event_mode;
    fmi2NewDiscreteStatesTYPE *new_discrete_states;
    fmi2EnterContinuousTimeModeTYPE *enter_continuous_time_mode;
    fmi2TerminateTYPE *terminate;
    FILE *out;
    const fmi2ValueReference *reals, *integers;
    size_t n_reals, n_integers;
} Host;

#define CHECK(call) do { if ((call) != fmi2OK) { fprintf(stderr, "fmi2_me_host: %s failed\n", \
                                                         #call); goto fail; } } while (0)

/* One row of OUT.csv: the time, whether the row comes just before an event update, and
 * the outputs as the FMU gives them now. */
static int record(Host *host, double time, int before_event) {
    double values[MAX_OUTPUTS];
    fmi2Integer ints[MAX_OUTPUTS];
    if (host->get_real(host->c, host->reals, host->n_reals, values) != fmi2OK
        || host->get_integer(host->c, host->integers, host->n_integers, ints) != fmi2OK) {
        fprintf(stderr, "fmi2_me_host: reading the outputs at t = %.17g s failed\n", time);
        return 0;
    }
    fprintf(host->out, "%.17g,%d", time, before_event);
    for (size_t k = 0; k < host->n_reals; k++) fprintf(host->out, ",%.17g", values[k]);
    for (size_t k = 0; k < host->n_integers; k++) fprintf(host->out, ",%d", (int)ints[k]);
    fputc('\n', host->out);
    return 1;
}

/* The event iteration (FMI 2.0 §3.2.2): fmi2NewDiscreteStates until the FMU needs no
 * more, then Continuous-Time Mode unless it asked to terminate. */
static int event_iteration(Host *host, fmi2EventInfo *info) {
    info->newDiscreteStatesNeeded = fmi2True;
    info->terminateSimulation = fmi2False;
    while (info->newDiscreteStatesNeeded && !info->terminateSimulation)
        if (host->new_discrete_states(host->c, info) != fmi2OK) {
            fprintf(stderr, "fmi2_me_host: fmi2NewDiscreteStates failed\n");
            return 0;
        }
    if (info->terminateSimulation) return 1;
    if (host->enter_continuous_time_mode(host->c) != fmi2OK) {
        fprintf(stderr, "fmi2_me_host: fmi2EnterContinuousTimeMode failed\n");
        return 0;
    }
    return 1;
}

int main(int argc, char **argv) {
    if (argc < 10) {
        fprintf(stderr, "fmi2_me_host: usage: see the comment at the top\n");
        return 2;
    }
    double h, stop;
    static fmi2ValueReference reals[MAX_OUTPUTS], integers[MAX_OUTPUTS];
    size_t n_reals, n_integers, nx, nz;
    if (!count(argv[3], "NX", MAX_STATES, &nx) || !count(argv[4], "NZ", MAX_INDICATORS, &nz)
        || !positive_number(argv[5], "STEP", &h) || !positive_number(argv[6], "STOP", &stop)
        || !parse_refs(HOST, argv[8], reals, MAX_OUTPUTS, &n_reals)
        || !parse_refs(HOST, argv[9], integers, MAX_OUTPUTS, &n_integers))
        return 2;
    for (int i = 10; i < argc; i++)
        if (strchr(argv[i], '=') == NULL) {
            fprintf(stderr, "fmi2_me_host: %s is not allowed: a start value is VR=VALUE\n",
                    argv[i]);
            return 2;
        }
    Library library = open_library(argv[1]);
    if (library == NULL) {
        fprintf(stderr, "fmi2_me_host: loading %s: %s\n", argv[1], load_error());
        return 1;
    }
    fmi2InstantiateTYPE *instantiate = need(HOST, library, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = need(HOST, library, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = need(HOST, library, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *leave = need(HOST, library, "fmi2ExitInitializationMode");
    fmi2SetRealTYPE *set_real = need(HOST, library, "fmi2SetReal");
    fmi2SetTimeTYPE *set_time = need(HOST, library, "fmi2SetTime");
    fmi2GetContinuousStatesTYPE *get_states = need(HOST, library, "fmi2GetContinuousStates");
    fmi2SetContinuousStatesTYPE *set_states = need(HOST, library, "fmi2SetContinuousStates");
    fmi2GetDerivativesTYPE *get_derivatives = need(HOST, library, "fmi2GetDerivatives");
    fmi2GetEventIndicatorsTYPE *get_indicators = need(HOST, library, "fmi2GetEventIndicators");
    fmi2CompletedIntegratorStepTYPE *completed =
        need(HOST, library, "fmi2CompletedIntegratorStep");
    fmi2FreeInstanceTYPE *free_instance = need(HOST, library, "fmi2FreeInstance");
    Host host = {NULL, need(HOST, library, "fmi2GetReal"), need(HOST, library, "fmi2GetInteger"),
                 need(HOST, library, "fmi2EnterEventMode"),
                 need(HOST, library, "fmi2NewDiscreteStates"),
                 need(HOST, library, "fmi2EnterContinuousTimeMode"),
                 need(HOST, library, "fmi2Terminate"),
                 NULL, reals, integers, n_reals, n_integers};

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    char resources[4096];
    resources_uri(argv[1], resources, sizeof resources);
    host.c = instantiate("me_host", fmi2ModelExchange, argv[2], resources, &callbacks,
                         fmi2False, fmi2False);
    if (host.c == NULL) { fprintf(stderr, "fmi2_me_host: fmi2Instantiate failed\n"); return 1; }
    host.out = fopen(argv[7], "wb");  /* "\n" rows on Windows too */
    if (host.out == NULL) { fprintf(stderr, "fmi2_me_host: cannot write %s\n", argv[7]);
                           goto fail; }

    long state_events = 0, time_events = 0, step_events = 0;
    fmi2EventInfo info;
    double time = 0.0;
    CHECK(setup(host.c, fmi2False, 0.0, time, fmi2True, stop));
    CHECK(enter(host.c));
    for (int i = 10; i < argc; i++) {
        fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
        double value = strtod(strchr(argv[i], '=') + 1, NULL);
        CHECK(set_real(host.c, &vr, 1, &value));
    }
    CHECK(leave(host.c));
    if (!event_iteration(&host, &info)) goto fail;
    if (info.terminateSimulation) {
        fprintf(stderr, "fmi2_me_host: the FMU asked to terminate at its initial event\n");
        goto fail;
    }
    int next_event_defined = info.nextEventTimeDefined != fmi2False;
    double next_event = info.nextEventTime;

    static double x[MAX_STATES], dx[MAX_STATES], z[MAX_INDICATORS], previous[MAX_INDICATORS];
    CHECK(get_indicators(host.c, z, nz));
    long n_steps = 0;
    for (;;) {
        if (!record(&host, time, 0)) goto fail;
        if (time > stop || isclose(time, stop)) break;
        /* The step ends on the grid start + n STEP, or at a time event before it, or at
         * STOP: as fmpy chooses them. */
        double next_regular = 0.0 + (double)(n_steps + 1) * h, next = next_regular;
        if (next_event_defined && next > next_event && !isclose(next, next_event))
            next = next_event;
        if (next > stop && !isclose(next, stop)) next = stop;
        int time_event = next_event_defined && isclose(next, next_event);

        /* Explicit Euler: x(t_next) = x(t) + (t_next - t) der(x)(t). */
        CHECK(get_states(host.c, x, nx));
        CHECK(get_derivatives(host.c, dx, nx));
        double dt = next - time;
        for (size_t i = 0; i < nx; i++) x[i] += dt * dx[i];
        CHECK(set_states(host.c, x, nx));
        memcpy(previous, z, nz * sizeof z[0]);
        CHECK(get_indicators(host.c, z, nz));
        int state_event = 0;
        for (size_t i = 0; i < nz; i++)
            if ((previous[i] < 0.0 && z[i] >= 0.0) || (previous[i] > 0.0 && z[i] <= 0.0))
                state_event = 1;
        time = next;
        CHECK(set_time(host.c, time));
        if (isclose(time, next_regular)) n_steps++;
        fmi2Boolean step_event = fmi2False, terminate_now = fmi2False;
        CHECK(completed(host.c, fmi2True, &step_event, &terminate_now));
        if (terminate_now) break;

        if (state_event || time_event || step_event) {
            state_events += state_event;
            time_events += time_event;
            step_events += step_event != fmi2False;
            if (!record(&host, time, 1)) goto fail;
            CHECK(host.enter_event_mode(host.c));
            if (!event_iteration(&host, &info)) goto fail;
            if (info.terminateSimulation) break;
            next_event_defined = info.nextEventTimeDefined != fmi2False;
            next_event = info.nextEventTime;
            /* The event may have changed the law an indicator follows (CrashPulse's turns
             * from v to x - x_peak (1 - e^2)): the next crossing is counted from now. */
            CHECK(get_indicators(host.c, z, nz));
        }
    }
    printf("state events %ld, time events %ld, step events %ld\n", state_events, time_events,
           step_events);
    fclose(host.out);
    host.out = NULL;
    CHECK(host.terminate(host.c));
    free_instance(host.c);
    return 0;

fail:
    if (host.out) fclose(host.out);
    free_instance(host.c);
    return 1;
}

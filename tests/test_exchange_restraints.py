"""The restraints' native FMUs as FMI 2.0 and 3.0 Model Exchange: the Belt (its payout
a continuous state, events where the slack is taken up, where the limiter yields and
holds, the pretensioner's firing a time event) and the Airbag (no continuous state; the
fill's start and end time events, contact a state event). An importer's solver, fmpy's
CVode and its explicit Euler, integrates them on inputs the tests prescribe; the results
are held against solutions written here, without the FMU: the closed form of each law for
those inputs, or scipy's solve_ivp with event location.

fmpy 0.3.32's ``simulate_fmu`` applies the inputs only in CVode's root function, not in
its right-hand side: the derivatives of a model whose inputs move (a ramp of the
occupant's excursion) are evaluated on the inputs of the last root check, one internal
step old (measured: the Belt's payout 2.1e-6 m off the closed form at 50 ms with a
relative tolerance of 1e-10). The CVode runs on moving inputs therefore drive fmpy's
CVode solver (``fmpy.sundials.CVodeSolver``) from a host loop of their own here
(``_cvode``), which sets the inputs of each time with the time, as FMI asks of a host;
``simulate_fmu`` runs the cases whose inputs are constant, and the Euler ones (its Euler
step reads the derivatives after the inputs of the step's start are applied).
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import fmpy
import fmpy.validation
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Model
from fmpy.fmi3 import FMU3Model
from fmpy.sundials import CVodeSolver

from crashfmu.fmu.native import build_native
from crashfmu.fmu.native3 import build_native3

#: The Belt's defaults (system_models/belt/README.md), written here for the solutions.
SLACK, STIFFNESS, DAMPING, LIMIT = 0.025, 1.5e5, 1.4e3, 2.0e4
FIRE_TIME, PRETENSION = 0.012, 0.02
TAU = DAMPING / STIFFNESS  # the yielding limiter's time constant [s]


@pytest.fixture(scope="module")
def belt2(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_native("Belt", tmp_path_factory.mktemp("belt2"))


@pytest.fixture(scope="module")
def belt3(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_native3("Belt", tmp_path_factory.mktemp("belt3"))


@pytest.fixture(params=["2.0", "3.0"])
def belt(request: pytest.FixtureRequest) -> Path:
    """The Belt's native FMU of each FMI version in turn."""
    return Path(request.getfixturevalue("belt2" if request.param == "2.0" else "belt3"))


# ------------------------------------------------------------------ a host of our own
Motion = Callable[[float], tuple[float, float]]  # t [s] -> (excursion d [m], d' [m/s])


@dataclass
class Run:
    """What ``_cvode`` recorded: the outputs at each time (events twice, before and
    after the update), and the times of the events with the indicators that crossed."""

    time: list[float] = field(default_factory=list)
    values: dict[str, list[float]] = field(default_factory=dict)
    events: list[tuple[float, tuple[int, ...]]] = field(default_factory=list)
    values_changed: list[bool] = field(default_factory=list)

    def array(self, name: str) -> np.ndarray:
        return np.asarray(self.values[name])


def _cvode(fmu: Path, motion: Motion, stop: float, outputs: list[str],
           start_values: dict[str, float] | None = None, interval: float = 1e-4,
           rtol: float = 1e-10) -> Run:
    """fmpy's CVode on the FMU's Model Exchange interface, the inputs of each time set
    with the time (the vehicle at rest, the occupant at ``motion``), the model's time
    events taken where it schedules them and its state events where CVode finds them."""
    md = fmpy.read_model_description(str(fmu))
    folder = fmpy.extract(str(fmu))
    try:
        ref = {v.name: v.valueReference for v in md.modelVariables}
        fmi3 = md.fmiVersion.startswith("3")
        model: Any = (FMU3Model if fmi3 else FMU2Model)(
            guid=md.guid, unzipDirectory=folder, instanceName="host",
            modelIdentifier=md.modelExchange.modelIdentifier)
        model.instantiate()
        set_real = model.setFloat64 if fmi3 else model.setReal
        get_real = model.getFloat64 if fmi3 else model.getReal
        if fmi3:
            model.enterInitializationMode(startTime=0.0)
        else:
            model.setupExperiment(startTime=0.0)
            model.enterInitializationMode()
        names = list(start_values or {})
        if names:
            set_real([ref[n] for n in names], [float(v) for v in (start_values or {}).values()])
        inputs = [ref[n] for n in ("x_vehicle", "v_vehicle", "x_occupant", "v_occupant")]

        def apply(t: float) -> None:
            d, rate = motion(t)
            set_real(inputs, [0.0, 0.0, d, rate])

        apply(0.0)
        model.exitInitializationMode()
        update = model.updateDiscreteStates if fmi3 else model.newDiscreteStates
        run = Run(values={n: [] for n in outputs})

        def record(t: float) -> None:
            run.time.append(t)
            for name, value in zip(outputs, get_real([ref[n] for n in outputs]), strict=True):
                run.values[name].append(value)

        def settle() -> tuple[bool, float]:
            needed, changed = True, False
            while needed:
                needed, _, _, moved, defined, when = update()
                changed = changed or bool(moved)
            run.values_changed.append(changed)
            return bool(defined), when

        defined, next_event = settle()
        model.enterContinuousTimeMode()

        def set_time(t: float) -> None:
            model.setTime(t)
            apply(t)

        class Inputs:  # what CVodeSolver's root function applies
            @staticmethod
            def apply(t: float) -> None:
                apply(t)

        solver = CVodeSolver(
            set_time=set_time, startTime=0.0, maxStep=stop / 50.0, relativeTolerance=rtol,
            nx=md.numberOfContinuousStates, nz=md.numberOfEventIndicators,
            get_x=model.getContinuousStates, set_x=model.setContinuousStates,
            get_dx=model.getContinuousStateDerivatives if fmi3 else model.getDerivatives,
            get_z=model.getEventIndicators,
            get_nominals=model.getNominalsOfContinuousStates, input=Inputs())
        t, n = 0.0, 0
        record(t)
        while t < stop:
            grid = min((n + 1) * interval, stop)
            target = min(grid, next_event) if defined else grid
            state_event, roots, t = solver.step(t, target)
            set_time(t)
            timed = defined and t == next_event
            if t == grid:
                n += 1
            if not (state_event or timed):
                record(t)
                continue
            record(t)
            model.enterEventMode()
            defined, next_event = settle()
            model.enterContinuousTimeMode()
            solver.reset(t)
            run.events.append((t, tuple(int(r) for r in roots) if state_event else ()))
            record(t)
        model.terminate()
        model.freeInstance()
        return run
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _ramp(speed: float) -> Motion:
    """The occupant moving into the belt at a constant ``speed`` [m/s] from d = 0."""
    return lambda t: (speed * t, speed)


# ------------------------------------------------------------------ the belt
def test_the_belt_carries_both_interfaces(belt: Path) -> None:
    model = fmpy.read_model_description(str(belt))
    assert model.modelExchange is not None
    assert model.coSimulation is not None
    assert model.numberOfContinuousStates == 1
    assert model.numberOfEventIndicators == 2
    derivative = model.derivatives[0].variable
    assert (derivative.name, derivative.unit, derivative.derivative.name) == (
        "der(payout)", "m/s", "payout")
    assert fmpy.validation.validate_fmu(str(belt)) == []


def _ramp_solution(speed: float, t: np.ndarray) -> tuple[float, float, np.ndarray]:
    """The belt's law for d = speed t (pretensioner idle, speed c < limit), solved by
    hand: slack until d = slack (t_engage), taut until k s + c d' reaches the limit
    (t_yield), then yielding with g = k s + c d' - limit = c V (1 - exp(-(t - t_yield) /
    tau)) and payout' = g / c. Returns t_engage, t_yield [s] and the payout [m] at t."""
    engage = SLACK / speed
    yielded = engage + (LIMIT - DAMPING * speed) / (STIFFNESS * speed)
    after = np.maximum(t - yielded, 0.0)
    payout = speed * after + speed * TAU * np.expm1(-after / TAU)
    return engage, yielded, payout


def test_cvode_follows_the_belts_closed_form_on_a_ramp(belt: Path) -> None:
    # The occupant at 5 m/s into the belt, the pretensioner idle: engage at 5 ms, yield at
    # 22.3 ms, then the payout's exponential approach to the excursion rate. CVode at
    # rtol 1e-10 (absolute: 1e-10 of the nominal, the slack) keeps the payout within
    # about 1e-10 of its 0.14 m; 1e-8 m leaves room for that and none for a wrong law (a
    # limiter off by 1 % of its force moves the payout by 0.1 mm). The two events depend
    # on the inputs and on a payout still exactly 0 (nothing was integrated before them):
    # CVode's root finding places each within 100 ulp of its time, 1e-12 s is above that.
    speed, stop = 5.0, 0.05
    run = _cvode(belt, _ramp(speed), stop, ["payout", "F", "engage_time"],
                 {"pretension": 0.0})
    engage, yielded, payout = _ramp_solution(speed, np.asarray(run.time))
    assert np.max(np.abs(run.array("payout") - payout)) < 1e-8
    assert [t for t, _ in run.events] == pytest.approx([engage, yielded], abs=1e-12)
    assert [roots for _, roots in run.events] == [(1, 0), (0, 1)]  # pull, then limit
    assert abs(run.array("engage_time")[-1] - engage) < 1e-12
    # Past the yield the tension is held at the limit.
    held = np.asarray(run.time) > yielded + 1e-9
    assert np.all(run.array("F")[held] == LIMIT)


def _decelerating(speed: float, deceleration: float) -> Motion:
    """The occupant into the belt at ``speed`` [m/s], slowing at ``deceleration``
    [m/s2]: d = V t - A t^2 / 2, d' = V - A t (it stops at V / A and comes back)."""
    return lambda t: (speed * t - deceleration * t * t / 2.0, speed - deceleration * t)


def _belt_by_solve_ivp(motion: Motion, stop: float) -> tuple[list[float], Any]:
    """The belt's law (README, "Equations"; pretensioner idle) integrated by scipy's
    solve_ivp at rtol 1e-12 mode by mode, each change of mode located as an event:
    slack (payout' = 0) until s = d - slack - payout rises through 0; taut (payout' =
    0) until k s + c d' rises through the limit (yield) or min(s, k s + c d') falls
    through 0 (slack again); yielding (payout' = d' - (limit - k s) / c) until k s + c d'
    falls back through the limit (hold). Returns the event times and the payout as a
    function of time."""
    from scipy.integrate import solve_ivp

    def stretch(t: float, payout: float) -> float:
        return motion(t)[0] - SLACK - payout

    def law(t: float, payout: float) -> float:
        return STIFFNESS * stretch(t, payout) + DAMPING * motion(t)[1]

    def event(function: Callable[[float, float], float], direction: float) -> Any:
        def crossing(t: float, y: np.ndarray) -> float:
            return function(t, float(y[0]))
        crossing.terminal = True  # type: ignore[attr-defined]
        crossing.direction = direction  # type: ignore[attr-defined]
        return crossing

    def rigid(t: float, y: np.ndarray) -> list[float]:
        return [0.0]

    def yielding(t: float, y: np.ndarray) -> list[float]:
        return [motion(t)[1] - (LIMIT - STIFFNESS * stretch(t, float(y[0]))) / DAMPING]

    modes = {
        "slack": (rigid, [(event(stretch, 1.0), "taut")]),
        "taut": (rigid, [(event(lambda t, p: law(t, p) - LIMIT, 1.0), "yielding"),
                         (event(lambda t, p: min(stretch(t, p), law(t, p)), -1.0),
                          "slack")]),
        "yielding": (yielding, [(event(lambda t, p: law(t, p) - LIMIT, -1.0), "taut")]),
    }
    mode, t, payout, events, pieces = "slack", 0.0, 0.0, [], []
    while t < stop:
        rhs, ways = modes[mode]
        # max_step: a rigid mode's payout' = 0 lets the steps grow to the whole run, and
        # an indicator that rises and falls again within one step goes unseen.
        solution = solve_ivp(rhs, (t, stop), [payout], rtol=1e-12, atol=1e-15,
                             max_step=1e-4, dense_output=True,
                             events=[e for e, _ in ways])
        pieces.append((t, solution.t[-1], solution.sol))
        t, payout = float(solution.t[-1]), float(solution.y[0][-1])
        if solution.status != 1:
            break
        which = next(i for i, found in enumerate(solution.t_events) if len(found))
        mode = ways[which][1]
        events.append(t)

    def payout_at(times: np.ndarray) -> np.ndarray:
        out = np.empty_like(times)
        for i, when in enumerate(times):
            _, _, sol = next(p for p in pieces if p[0] <= when <= p[1])
            out[i] = sol(when)[0]
        return out

    return events, payout_at


def test_cvode_follows_solve_ivp_through_yield_hold_and_slack(belt: Path) -> None:
    # The occupant at 8 m/s, slowing at 160 m/s2 (stopping at 50 ms, then moving back):
    # the belt engages, yields, holds again as the occupant slows, and goes slack as it
    # moves away: four events. The engagement and the yield come before anything was
    # integrated (the payout is still exactly 0 there): 1e-12 s, as on the ramp. The hold
    # and the slack follow from the integrated payout: an error dp in it moves them by k
    # dp over the indicator's slope (about 2e5 N/s at the hold), 1e-10 m of payout by
    # 1e-10 s; 1e-9 s leaves room for that. The payout within 1e-8 m, as on the ramp.
    motion, stop = _decelerating(8.0, 160.0), 0.09
    run = _cvode(belt, motion, stop, ["payout", "F"], {"pretension": 0.0})
    events, payout_at = _belt_by_solve_ivp(motion, stop)
    found = [t for t, _ in run.events]
    assert len(found) == len(events) == 4, (found, events)
    assert found[:2] == pytest.approx(events[:2], abs=1e-12)
    assert found[2:] == pytest.approx(events[2:], abs=1e-9)
    assert [roots for _, roots in run.events] == [(1, 0), (0, 1), (0, -1), (-1, 0)]
    assert np.max(np.abs(run.array("payout") - payout_at(np.asarray(run.time)))) < 1e-8
    assert run.array("F")[-1] == 0.0  # slack again at the end


def test_the_pretensioner_fires_as_a_time_event(belt: Path) -> None:
    # The occupant at rest 20 mm into its 25 mm of slack; at 12 ms the pretensioner takes
    # 20 mm of it, so the belt is 15 mm taut at once: with a limit of 2 kN (below k s =
    # 2.25 kN) the limiter yields from there, and with d' = 0 g = k s - limit decays as
    # exp(-(t - t_fire) / tau): payout = g0 / k (1 - exp(-(t - t_fire) / tau)). fmpy's own
    # loop (simulate_fmu: the inputs are constant) steps to the time the FMU schedules:
    # the event is at the fire time to the bit (1e-12 s allows for nothing but rounding),
    # and the belt engages there. The payout within 1e-8 m of its 0.17 mm.
    limit, d0 = 2000.0, 0.02
    result = fmpy.simulate_fmu(
        str(belt), fmi_type="ModelExchange", stop_time=0.03, relative_tolerance=1e-10,
        record_events=True, output=["payout", "F", "engage_time"],
        start_values={"load_limit": limit, "x_occupant": d0})
    time = result["time"]
    at_fire = np.flatnonzero(time == FIRE_TIME)
    assert len(at_fire) >= 2  # recorded before and after the event
    assert abs(result["engage_time"][-1] - FIRE_TIME) < 1e-12
    assert np.all(result["F"][time < FIRE_TIME] == 0.0)
    g0 = STIFFNESS * (d0 - (SLACK - PRETENSION)) - limit
    after = np.maximum(time - FIRE_TIME, 0.0)
    exact = g0 / STIFFNESS * -np.expm1(-after / TAU)
    assert np.max(np.abs(result["payout"] - exact)) < 1e-8


def test_a_start_time_other_than_0_is_first_contact_as_in_co_simulation(belt: Path
                                                                         ) -> None:
    # The model counts time from first contact, the start time (docs/fmu.md): a
    # co-simulation run from t = 1 s fires the pretensioner at 1.012 s and says
    # engage_time = 12 ms. Under Model Exchange the Belt took the host's time as its own,
    # so it fired at once, at t = 1 s (1 s >= fire_time), and engaged "at 1 s". The run
    # of the test above, started at 1 s, must be that run moved by 1 s: the firing at
    # 1 s + fire_time (as the FMU schedules it: 1e-12 s allows for the rounding of the
    # sum), engage_time 12 ms to the bit of that test's (1e-12 s), the payout the same
    # closed form in the time since the firing (1e-8 m, as there).
    limit, d0, start = 2000.0, 0.02, 1.0
    common = {"relative_tolerance": 1e-10, "output": ["payout", "F", "engage_time"],
              "start_values": {"load_limit": limit, "x_occupant": d0}}
    result = fmpy.simulate_fmu(str(belt), fmi_type="ModelExchange", start_time=start,
                               stop_time=start + 0.03, record_events=True, **common)
    cosim = fmpy.simulate_fmu(str(belt), fmi_type="CoSimulation", start_time=start,
                              stop_time=start + 0.03, output_interval=1e-3, **common)
    time = result["time"]
    fired = time[np.flatnonzero(np.diff(result["F"]) > 0)[0] + 1]
    assert abs(fired - (start + FIRE_TIME)) < 1e-12
    assert np.all(result["F"][time < start + FIRE_TIME - 1e-12] == 0.0)
    assert abs(result["engage_time"][-1] - FIRE_TIME) < 1e-12
    assert abs(cosim["engage_time"][-1] - FIRE_TIME) < 1e-12
    g0 = STIFFNESS * (d0 - (SLACK - PRETENSION)) - limit
    after = np.maximum(time - start - FIRE_TIME, 0.0)
    exact = g0 / STIFFNESS * -np.expm1(-after / TAU)
    assert np.max(np.abs(result["payout"] - exact)) < 1e-8


def test_a_saved_state_carries_the_start_time_its_model_counts_from(belt: Path) -> None:
    # A Model Exchange state saved at t = 1.005 s in a run from t = 1 s, restored into an
    # instance started at 0: the model counts from the start of the run the state came
    # from, so at 1.005 s it is 5 ms after first contact and has not fired: the event
    # update schedules the firing at 1.012 s (counted from 0 it would fire at once, and
    # schedule nothing).
    md = fmpy.read_model_description(str(belt))
    fmi3 = md.fmiVersion.startswith("3")
    folder = fmpy.extract(str(belt))
    try:
        models: list[Any] = []
        for start in (1.0, 0.0):
            model: Any = (FMU3Model if fmi3 else FMU2Model)(
                guid=md.guid, unzipDirectory=folder, instanceName=f"from {start}",
                modelIdentifier=md.modelExchange.modelIdentifier)
            model.instantiate()
            if fmi3:
                model.enterInitializationMode(startTime=start)
            else:
                model.setupExperiment(startTime=start)
                model.enterInitializationMode()
            model.exitInitializationMode()
            (model.updateDiscreteStates if fmi3 else model.newDiscreteStates)()
            model.enterContinuousTimeMode()
            models.append(model)
        first, second = models
        first.setTime(1.005)
        second.setFMUState(first.getFMUState()) if fmi3 else \
            second.setFMUstate(first.getFMUstate())
        second.setTime(1.005)
        second.enterEventMode()
        info = (second.updateDiscreteStates if fmi3 else second.newDiscreteStates)()
        assert (bool(info[4]), float(info[5])) == (True, 1.0 + FIRE_TIME)
        for model in models:
            model.terminate()
            model.freeInstance()
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def test_the_event_updates_schedule_the_firing_and_report_a_jump(belt: Path) -> None:
    # Without a damper the yielding payout is algebraic (k s = limit): at the firing it
    # jumps, and the update says so (valuesOfContinuousStatesChanged), so that a solver
    # restarts from the new payout. The updates after initialisation schedule the firing
    # (nextEventTime = fire_time); the one at the firing schedules nothing more.
    limit, d0 = 2000.0, 0.02
    run = _cvode(belt, lambda t: (d0, 0.0), 0.02, ["payout", "F", "engage_time"],
                 {"load_limit": limit, "damping": 0.0})
    assert [t for t, _ in run.events] == [FIRE_TIME]
    assert run.values_changed == [False, True]  # after initialisation, at the firing
    jump = d0 - (SLACK - PRETENSION) - limit / STIFFNESS
    assert run.array("payout")[-1] == pytest.approx(jump, rel=1e-12)
    assert run.array("F")[-1] == pytest.approx(limit, rel=1e-9)


def _update_after_initialisation(fmu: Path, start_values: dict[str, float]
                                 ) -> tuple[bool, float]:
    """(nextEventTimeDefined, nextEventTime) of the event update that follows
    initialisation, with fmpy's Model Exchange wrapper of the FMU's version."""
    md = fmpy.read_model_description(str(fmu))
    folder = fmpy.extract(str(fmu))
    try:
        ref = {v.name: v.valueReference for v in md.modelVariables}
        fmi3 = md.fmiVersion.startswith("3")
        model: Any = (FMU3Model if fmi3 else FMU2Model)(
            guid=md.guid, unzipDirectory=folder, instanceName="host",
            modelIdentifier=md.modelExchange.modelIdentifier)
        model.instantiate()
        if fmi3:
            model.enterInitializationMode(startTime=0.0)
        else:
            model.setupExperiment(startTime=0.0)
            model.enterInitializationMode()
        for name, value in start_values.items():
            (model.setFloat64 if fmi3 else model.setReal)([ref[name]], [value])
        model.exitInitializationMode()
        info = (model.updateDiscreteStates if fmi3 else model.newDiscreteStates)()
        model.terminate()
        model.freeInstance()
        return bool(info[4]), float(info[5])
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def test_time_events_are_the_models_own(belt: Path, tmp_path: Path) -> None:
    # The Belt schedules its pretensioner's firing; with nothing to fire (pretension 0)
    # or already fired at the start (fire_time 0) it schedules nothing. CrashPulse has no
    # time event: none is defined, in either version.
    assert _update_after_initialisation(belt, {}) == (True, FIRE_TIME)
    assert _update_after_initialisation(belt, {"fire_time": 0.03}) == (True, 0.03)
    assert _update_after_initialisation(belt, {"pretension": 0.0})[0] is False
    assert _update_after_initialisation(belt, {"fire_time": 0.0})[0] is False
    fmi3 = fmpy.read_model_description(str(belt)).fmiVersion.startswith("3")
    crashpulse = (build_native3 if fmi3 else build_native)("CrashPulse", tmp_path)
    assert _update_after_initialisation(crashpulse, {})[0] is False


def test_euler_converges_at_first_order_on_the_belt(belt: Path) -> None:
    # fmpy's explicit Euler on the ramp of the closed-form test: its global error is O(h),
    # so halving the step halves it (a ratio of 2; 1.6 to 2.4 allows for the events,
    # which Euler finds only to within a step). Its Euler step reads the derivatives
    # after applying the inputs of the step's start, so simulate_fmu serves.
    speed, stop = 5.0, 0.05
    table = np.array([(0.0, 0.0, 0.0, 0.0, speed), (stop, 0.0, 0.0, speed * stop, speed)],
                     dtype=[("time", float), ("x_vehicle", float), ("v_vehicle", float),
                            ("x_occupant", float), ("v_occupant", float)])
    errors = []
    for step in (4e-5, 2e-5, 1e-5):
        result = fmpy.simulate_fmu(
            str(belt), fmi_type="ModelExchange", stop_time=stop, solver="Euler",
            step_size=step, output_interval=step, input=table, output=["payout"],
            start_values={"pretension": 0.0})
        _, _, exact = _ramp_solution(speed, result["time"])
        errors.append(float(np.max(np.abs(result["payout"] - exact))))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(1.6 < r < 2.4 for r in ratios), (errors, ratios)


# ------------------------------------------------------------------ the airbag
#: The Airbag's defaults (system_models/airbag/README.md), written here for the solutions.
BAG_FIRE, BAG_FILL, GAP, BAG_K, BAG_C, VENT = 0.02, 0.03, 0.127, 6.0e4, 1.0e3, 5.0e3


@pytest.fixture(scope="module")
def airbag2(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_native("Airbag", tmp_path_factory.mktemp("airbag2"))


@pytest.fixture(scope="module")
def airbag3(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_native3("Airbag", tmp_path_factory.mktemp("airbag3"))


@pytest.fixture(params=["2.0", "3.0"])
def airbag(request: pytest.FixtureRequest) -> Path:
    """The Airbag's native FMU of each FMI version in turn."""
    return Path(request.getfixturevalue("airbag2" if request.param == "2.0" else "airbag3"))


def _ramp_table(speed: float, stop: float) -> np.ndarray:
    """fmpy's input table of the occupant moving at ``speed`` [m/s] from d = 0."""
    return np.array([(0.0, 0.0, 0.0, 0.0, speed), (stop, 0.0, 0.0, speed * stop, speed)],
                    dtype=[("time", float), ("x_vehicle", float), ("v_vehicle", float),
                           ("x_occupant", float), ("v_occupant", float)])


def _airbag_force(time: np.ndarray, depth: np.ndarray, rate: float) -> np.ndarray:
    """The airbag's law (README, "Equations"): fill (t) min(vent, max(0, k p + c p'))
    while p > 0."""
    fill = np.clip((time - BAG_FIRE) / BAG_FILL, 0.0, 1.0)
    held = np.clip(BAG_K * depth + BAG_C * rate, 0.0, VENT)
    return np.where(depth > 0.0, fill * held, 0.0)


def test_the_airbag_carries_both_interfaces_without_a_state(airbag: Path) -> None:
    model = fmpy.read_model_description(str(airbag))
    assert model.modelExchange is not None
    assert model.coSimulation is not None
    assert model.numberOfContinuousStates == 0  # the force is the law of inputs and clock
    assert model.numberOfEventIndicators == 2
    assert fmpy.validation.validate_fmu(str(airbag)) == []


def test_cvode_meets_the_airbag_at_its_time_and_state_events(airbag: Path) -> None:
    # The occupant at 3 m/s from its seat: the bag fires at 20 ms and is full at 50 ms,
    # time events the FMU schedules, which fmpy's loop steps to exactly (1e-12 s leaves
    # room for nothing but rounding); the occupant meets it at gap / V = 42.3 ms, during
    # the fill, and the vents take over at 53.4 ms: state events, which CVode's root
    # finding places within 100 ulp of their times (the indicators depend on the inputs
    # only, so nothing integrated moves them): 1e-12 s. No state is integrated, so the
    # force is the law at each time, to rounding (1e-9 N of its kilonewtons).
    # simulate_fmu serves here: with no state, the inputs the root function applies are
    # all the model reads.
    speed, stop = 3.0, 0.08
    result = fmpy.simulate_fmu(
        str(airbag), fmi_type="ModelExchange", stop_time=stop, input=_ramp_table(speed, stop),
        relative_tolerance=1e-10, record_events=True,
        output=["F", "fill", "contact_time", "penetration"])
    time = result["time"]
    events = time[np.flatnonzero(np.diff(time) == 0.0)]  # recorded before and after each
    contact = GAP / speed
    vented = (GAP + (VENT - BAG_C * speed) / BAG_K) / speed  # k p + c p' = vent_force
    assert events == pytest.approx([BAG_FIRE, contact, BAG_FIRE + BAG_FILL, vented],
                                   abs=1e-12)
    fill = result["fill"]
    assert np.all(fill[time <= BAG_FIRE] == 0.0)
    assert np.all(fill[time >= BAG_FIRE + BAG_FILL] == 1.0)
    assert abs(result["contact_time"][-1] - contact) < 1e-12
    exact = _airbag_force(time, speed * time - GAP, speed)
    assert np.max(np.abs(result["F"] - exact)) < 1e-9


def test_an_occupant_in_the_bags_place_is_met_at_the_firing(airbag: Path) -> None:
    # The occupant at rest 10 mm past the gap: the bag pushes from the moment it fires,
    # a time event; contact_time is the fire time (to 1e-12 s, rounding only), and the
    # force grows with the fill from there, k p fill.
    depth = 0.01
    result = fmpy.simulate_fmu(
        str(airbag), fmi_type="ModelExchange", stop_time=0.06, relative_tolerance=1e-10,
        record_events=True, output=["F", "contact_time"],
        start_values={"x_occupant": GAP + depth})
    assert abs(result["contact_time"][-1] - BAG_FIRE) < 1e-12
    exact = _airbag_force(result["time"], np.full(len(result["time"]), depth), 0.0)
    assert np.max(np.abs(result["F"] - exact)) < 1e-9


def test_euler_finds_the_airbags_events_within_a_step(airbag: Path) -> None:
    # With no state Euler integrates nothing: the force at each step is the law, and the
    # fill's time events are stepped to exactly. A state event is seen at the end of a
    # step: fmpy's Euler reads the indicators after each step before it applies that
    # time's inputs, so a crossing the inputs drive is seen at the end of the step after
    # the one it fell in: contact_time is within two steps after the exact time, and so
    # converges at first order in the step.
    speed, stop = 3.0, 0.08
    contact = GAP / speed
    for step in (1e-4, 5e-5):
        result = fmpy.simulate_fmu(
            str(airbag), fmi_type="ModelExchange", stop_time=stop, solver="Euler",
            step_size=step, output_interval=step, input=_ramp_table(speed, stop),
            record_events=True, output=["F", "contact_time"])
        found = result["contact_time"][-1]
        assert 0.0 <= found - contact <= 2 * step * (1 + 1e-9), (step, found - contact)
        time = result["time"]
        assert np.any(time == BAG_FIRE)
        assert np.any(time == BAG_FIRE + BAG_FILL)
        exact = _airbag_force(time, speed * time - GAP, speed)
        assert np.max(np.abs(result["F"] - exact)) < 1e-9


# ------------------------------------------------------------------ by hand, as a C host
def test_refusals_and_a_model_with_no_state_by_hand(belt2: Path, airbag2: Path,
                                                     tmp_path: Path) -> None:
    # Driven call by call, as a C host drives the library (fmi2_raw). An input that is no
    # finite number is refused where the model would use it, in one line naming it and
    # what is allowed, as doStep refuses it (fmi2Error: values stay readable, and a reset
    # leads on, as for every refusal of the core). The Airbag has no
    # continuous state: a host passes arrays of no element (NULL) for them, and a count
    # other than 0 is refused in one line.
    from ctypes import byref, c_double, c_size_t

    from fmi2_raw import ERROR, OK, Fmu, extract
    from fmi2_types import EventInfo

    info = EventInfo()
    belt = Fmu(extract(belt2, tmp_path / "belt")).instantiate(fmu_type=0)
    belt.initialize()
    assert belt.call("fmi2NewDiscreteStates", byref(info)) == OK
    assert (info.nextEventTimeDefined, info.nextEventTime) == (1, FIRE_TIME)
    assert belt.call("fmi2EnterContinuousTimeMode") == OK
    assert belt.set_real(x_occupant=float("nan")) == OK
    derivative = (c_double * 1)()
    assert belt.call("fmi2GetDerivatives", derivative, c_size_t(1)) == ERROR
    assert belt.messages[-1][2] == ("Belt: fmi2GetDerivatives refused: excursion = nan m is "
                                    "not allowed: excursion must be a finite number")
    assert belt.get_real("payout") == {"payout": 0.0}  # values stay readable
    assert belt.call("fmi2Reset") == OK  # the way on from an error, as for CrashPulse
    belt.initialize(x_occupant=0.03, v_occupant=1.0)
    assert belt.call("fmi2NewDiscreteStates", byref(info)) == OK
    assert belt.call("fmi2EnterContinuousTimeMode") == OK
    assert belt.call("fmi2GetDerivatives", derivative, c_size_t(1)) == OK
    assert derivative[0] == 0.0  # taut below the limit: the limiter is rigid
    belt.free()
    bag = Fmu(extract(airbag2, tmp_path / "airbag")).instantiate(fmu_type=0)
    bag.initialize()
    assert bag.call("fmi2NewDiscreteStates", byref(info)) == OK
    assert (info.nextEventTimeDefined, info.nextEventTime) == (1, BAG_FIRE)
    assert bag.call("fmi2EnterContinuousTimeMode") == OK
    for function in ("fmi2GetContinuousStates", "fmi2GetDerivatives",
                     "fmi2GetNominalsOfContinuousStates", "fmi2SetContinuousStates"):
        assert bag.call(function, None, c_size_t(0)) == OK, bag.messages
    indicators = (c_double * 2)()
    assert bag.call("fmi2GetEventIndicators", indicators, c_size_t(2)) == OK
    # At rest at its seat: p = -gap, the law k p = -7.6 kN, the smaller of the two.
    assert list(indicators) == [-BAG_K * GAP, -BAG_K * GAP - VENT]
    assert bag.call("fmi2GetContinuousStates", indicators, c_size_t(1)) == ERROR
    assert bag.messages[-1][2] == ("Airbag: fmi2GetContinuousStates refused: 1 continuous "
                                   "states were asked for: Airbag has 0")
    bag.free()


def test_a_system_knows_the_restraints_model_exchange_builds(native_dir: Path) -> None:
    # A component is crashfmu's model when its variables are exactly that model's: the
    # native Belt's der(payout) must not make it a foreign model in the shipped systems.
    from crashfmu.systems.ssp import read_ssp

    system = read_ssp(native_dir / "BeltAirbagOccupantOneWay.ssp")
    for component in ("belt", "airbag"):
        assert system.models[component].crashfmu, component

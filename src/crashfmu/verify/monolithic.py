"""A coupled system as one ODE integrated by solve_ivp, composed from each model's law: what
nobody co-simulated.

Each model's folder holds its *law* (``registry.ModelEntry.law``, e.g.
``system_models/belt/belt_law.py``): the model's equations written out again on purpose,
without the FMUs' code (standard library and ``math`` only, nothing of ``crashfmu.model``
nor the C files), so that the co-simulation is checked against something that does not
share its code: a check that shared it would only agree with itself. A law is continuous
in time (``Law``): its states, its outputs from states and inputs, its derivatives, its
modes and the event functions that switch them.

``integrate`` wires the laws of a system's components by the system's connections, exactly
as the co-simulation wires the FMUs, and integrates them together (DOP853). Outputs are
evaluated in the order their direct feedthroughs chain (a loop of them is refused); every
change of mode is an event located by solve_ivp, or a time of a law's clock the
integration stops at, after which the integration starts again in the new modes, each
mode integrating its own smooth law. A user's model registered with a law (``register``)
gets this check with no edit to crashfmu.
"""

from __future__ import annotations

import hashlib
import importlib.util
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, cast

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp

from ..errors import InputError, IntegrationFailed
from ..registry import ModelEntry, entry
from ..systems.run import with_overrides
from ..systems.ssp import SystemDefinition

__all__ = ["CLOCK", "Law", "integrate", "law_of", "load_law"]

#: The name ``Law.switch`` is called with at a time of a law's clock (``Law.clock``).
CLOCK = "clock"

#: A law's inputs and outputs as the composer hands them over: name -> value.
Values = Mapping[str, float]
#: A record a law may run on: times [s] and accelerations [m/s^2] from t = 0.
Record = tuple[Sequence[float], Sequence[float]]


class Law(Protocol):
    """A model's equations in continuous time, in its present mode.

    A law file (standard library and ``math`` only) defines ``law(parameters)``, which
    takes the model's parameter values by name (SI units, every parameter of its spec) and
    returns a new object of this shape. In each method ``t`` is the time [s] from first
    contact, ``y`` the law's own states (in the order of ``states``) and ``u`` its inputs
    by name (an input no connection feeds is 0).
    """

    #: The names of the continuous states (may be empty).
    states: tuple[str, ...]
    #: A typical magnitude of each state (its unit), for the absolute tolerance.
    scales: tuple[float, ...]
    #: Every output, with the inputs it reads at the same instant (its direct
    #: feedthrough): the order the composer evaluates outputs in.
    feedthrough: Mapping[str, tuple[str, ...]]
    #: The longest step [s] that keeps solve_ivp's dense output at its steps' accuracy
    #: (``math.inf``: no limit of this law's).
    max_step: float
    #: Times [s] at which the law changes by its clock alone (a firing, the end of a
    #: fill): the integration stops at each and calls ``switch(CLOCK, ...)``.
    clock: tuple[float, ...]

    def start(self) -> list[float]:
        """The states at t = 0."""
        ...

    def output(self, name: str, t: float, y: Sequence[float], u: Values) -> float:
        """Output ``name`` in the present mode (``u`` holds at least its feedthrough)."""
        ...

    def derivatives(self, t: float, y: Sequence[float], u: Values) -> list[float]:
        """The states' time derivatives in the present mode."""
        ...

    def events(self) -> dict[str, int]:
        """The events that end the present mode: name -> direction of the zero crossing
        (+1 rising, -1 falling, 0 either)."""
        ...

    def guard(self, name: str, t: float, y: Sequence[float], u: Values) -> float:
        """The function whose zero is event ``name``."""
        ...

    def switch(self, name: str, t: float, y: Sequence[float], u: Values) -> list[float]:
        """Enter the mode after event ``name`` (or ``CLOCK`` at a time of ``clock``) at
        ``t``; the states from then on (the same ``y`` where nothing jumps)."""
        ...


def load_law(model: ModelEntry) -> Callable[[dict[str, float]], Law]:
    """The ``law`` function of a model's law file (``model.law`` in ``model.path()``).

    Loaded under a private name made of the file's stem and its path
    (``_crashfmu_law_belt_law_1a2b3c4d``), as ``registry.load_physics`` loads a user's
    physics: two users' ``spring_law.py`` do not replace each other, nor any module of
    crashfmu.

    Raises
    ------
    InputError
        For a model with no law, a law that is not a plain ``.py`` file name inside the
        model's folder, or a file that defines no ``law``.
    """
    if not model.law:
        raise InputError(f"{model.name} has no law (ModelEntry.law): the monolithic check "
                         f"needs one per component, a {model.name.lower()}_law.py in its "
                         f"folder (CONTRIBUTING.md)")
    if Path(model.law).name != model.law or not model.law.endswith(".py"):
        raise InputError(f"{model.name}: law {model.law!r} must be the name of a .py file "
                         f"inside the model's folder, with no folder in it")
    path = (model.path() / model.law).resolve()
    return _load(path, model.name)


_LOADED: dict[Path, Callable[[dict[str, float]], Law]] = {}


def _load(path: Path, model: str) -> Callable[[dict[str, float]], Law]:
    if path in _LOADED:
        return _LOADED[path]
    tag = hashlib.sha256(str(path).encode()).hexdigest()[:8]
    stem = "".join(c if c.isalnum() else "_" for c in path.stem)
    name = f"_crashfmu_law_{stem}_{tag}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None or not path.is_file():
        raise InputError(f"{model}: its law {path} is not a Python file that can be loaded")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    make = getattr(module, "law", None)
    if not callable(make):
        raise InputError(f"{path}: defines no law(parameters) (see "
                         f"crashfmu.verify.monolithic.Law)")
    _LOADED[path] = cast(Callable[[dict[str, float]], Law], make)
    return _LOADED[path]


def law_of(system: SystemDefinition, component: str, record: Record | None = None) -> Law:
    """A new law of one component of ``system``, with its bound parameter values over its
    spec's defaults; ``record``, for a law that takes one (MeasuredPulse's), its record."""
    model = entry(system.components[component])
    values = {name: p.default for name, p in model.spec.parameters.items()}
    values.update(system.bound(component))
    if record is None:
        return load_law(model)(values)
    return cast(Callable[..., Law], load_law(model))(values, record)


@dataclass
class _Component:
    name: str
    law: Law
    first: int  # its states are y[first:first + len(law.states)]
    inputs: dict[str, tuple[str, str] | None]  # input -> the (component, output) feeding it
    stop: int = 0  # and end before y[stop]

    def __post_init__(self) -> None:
        self.stop = self.first + len(self.law.states)


def integrate(system: SystemDefinition, time: ArrayLike, *,
              parameters: dict[str, float] | None = None,
              rtol: float = 1e-11, records: Mapping[str, Record] | None = None) -> np.ndarray:
    """Integrate a system's components' laws together as one ODE; sample at ``time`` [s].

    Parameters
    ----------
    system
        The system (``systems.ssp.load_system_source`` or ``read_ssp``); every component's
        model needs a law.
    time
        Sample times [s]: one-dimensional, increasing, from 0.
    parameters
        Overrides by ``"component.name"`` (SI units), applied with the system's
        ``[follows]`` as a co-simulated run applies them (``systems.run.with_overrides``).
    rtol
        solve_ivp's relative tolerance (the absolute one is ``rtol`` times each state's
        scale).
    records
        By component: the record (times [s], accelerations [m/s^2] from t = 0) its law
        runs on, for a law that takes one (MeasuredPulse's; by default its FMU's default
        record).

    Returns
    -------
    numpy.ndarray
        A structured array with ``time`` and the columns of the system's ``[record]``
        (every output as ``component.output`` if it has none).

    Raises
    ------
    InputError
        For a bad time grid, a component with no law, a connection or record naming
        what a law does not have, or outputs whose feedthroughs form a loop.
    """
    t_eval = np.asarray(time, dtype=float)
    if t_eval.ndim != 1 or t_eval.size == 0 or t_eval[0] != 0 \
            or np.any(np.diff(t_eval) <= 0):
        raise InputError("time must be one-dimensional, increasing and start at 0 s")
    if parameters:
        system = with_overrides(system, parameters)[0]
    parts = _wire(system, records or {})
    order = _order(system.name, parts)
    record = system.record or {f"{c}.{o}": (c, o) for c, part in parts.items()
                               for o in part.law.feedthrough}
    for column, (c, o) in record.items():
        if c not in parts or o not in parts[c].law.feedthrough:
            raise InputError(f"{system.name}: [record] {column} = {c}.{o} is not an output "
                             f"of a law of the system")
    composed = _Composed(parts, order)
    y = np.array([v for part in parts.values() for v in part.law.start()], dtype=float)
    scales = np.array([s for part in parts.values() for s in part.law.scales], dtype=float)
    if y.size != scales.size:
        raise InputError(f"{system.name}: a law gives start values and scales of different "
                         f"lengths")
    max_step = min([part.law.max_step for part in parts.values()] + [math.inf])
    breaks = sorted({b for part in parts.values() for b in part.law.clock})
    out = np.zeros(t_eval.size, dtype=[("time", np.float64)]
                   + [(column, np.float64) for column in record])
    out["time"] = t_eval
    t0, t_stop, done = 0.0, float(t_eval[-1]), 0
    for _ in range(100_000):
        if t0 >= t_stop:
            break
        found = [(part, name, direction) for part in parts.values()
                 for name, direction in part.law.events().items()]
        events = [_event(composed, part, name, direction) for part, name, direction in found]
        t_next = next((b for b in breaks if t0 < b < t_stop), t_stop)
        sol = solve_ivp(composed.rhs, (t0, t_next), y, method="DOP853", rtol=rtol,
                        atol=rtol * scales if scales.size else rtol, events=events,
                        dense_output=True, max_step=max_step,
                        first_step=min(max_step, 1e-6 * (t_next - t0), t_next - t0))
        if not sol.success:
            raise IntegrationFailed(f"{system.name}: solve_ivp failed at t = {t0:g} s: "
                               f"{sol.message}")
        t_end = float(sol.t[-1])
        stop = int(np.searchsorted(t_eval, t_end, side="left" if sol.status == 1 else "right"))
        if stop > done:
            samples = sol.sol(t_eval[done:stop])
            for i, ti in enumerate(t_eval[done:stop]):
                values = composed.evaluate(float(ti), samples[:, i])
                row = out[done + i]
                for column, key in record.items():
                    row[column] = values[key]
            done = stop
        if sol.status != 1:  # reached a time of a clock, or the end
            t0, y = t_next, np.array(sol.y[:, -1])
            if t0 < t_stop:
                y = composed.switch_all(CLOCK, t0, y)
            continue
        which = next(i for i, te in enumerate(sol.t_events) if te.size)
        t0 = float(sol.t_events[which][0])
        y = np.array(sol.y_events[which][0], dtype=float)
        part, name, _ = found[which]
        y = composed.switch(part, name, t0, y)
    else:
        raise IntegrationFailed(f"{system.name}: more than 100000 events: the monolithic model "
                           f"gives up")
    if done < t_eval.size:
        raise IntegrationFailed(f"{system.name}: the monolithic integration stopped at "
                           f"t = {t0:g} s")
    return out


def _wire(system: SystemDefinition, records: Mapping[str, Record]
          ) -> dict[str, _Component]:
    """Each component's law, where its states sit, and what feeds each of its inputs."""
    parts: dict[str, _Component] = {}
    first = 0
    for component, model in system.components.items():
        law = law_of(system, component, records.get(component))
        inputs: dict[str, tuple[str, str] | None] = dict.fromkeys(entry(model).spec.inputs)
        parts[component] = _Component(component, law, first, inputs)
        first += len(law.states)
    for (src, output), (dst, variable) in system.connections:
        if output not in parts[src].law.feedthrough:
            raise InputError(f"{system.name}: connection {src}.{output} -> {dst}.{variable}: "
                             f"{output} is not an output of {src}'s law (its outputs: "
                             f"{', '.join(parts[src].law.feedthrough)})")
        if variable not in parts[dst].inputs:
            raise InputError(f"{system.name}: connection {src}.{output} -> {dst}.{variable}: "
                             f"{variable} is not an input of {dst} (its inputs: "
                             f"{', '.join(parts[dst].inputs) or 'none'})")
        parts[dst].inputs[variable] = (src, output)
    return parts


def _order(name: str, parts: dict[str, _Component]) -> list[tuple[str, str]]:
    """Every (component, output) in an order where each comes after the outputs its direct
    feedthrough reads; InputError naming the loop if there is none."""
    needs = {(c, o): [part.inputs[i] for i in inputs if part.inputs.get(i) is not None]
             for c, part in parts.items() for o, inputs in part.law.feedthrough.items()}
    order: list[tuple[str, str]] = []
    state: dict[tuple[str, str], int] = {}  # 1 being visited, 2 placed

    def visit(node: tuple[str, str], path: list[tuple[str, str]]) -> None:
        if state.get(node) == 2:
            return
        if state.get(node) == 1:
            loop = [*path[path.index(node):], node]
            raise InputError(f"{name}: an algebraic loop of direct feedthroughs, "
                             f"{' -> '.join(f'{c}.{o}' for c, o in loop)}: the monolithic "
                             f"model evaluates outputs in order and cannot solve a loop")
        state[node] = 1
        for source in needs[node]:
            visit(cast(tuple[str, str], source), [*path, node])
        state[node] = 2
        order.append(node)

    for node in needs:
        visit(node, [])
    return order


#: One output in the order of evaluation: component, output, the law's ``output``, where
#: the component's states are, and the (component, input) pairs the output feeds.
_Step = tuple[str, str, Callable[[str, float, Sequence[float], Values], float], int, int,
              tuple[tuple[str, str], ...]]


class _Composed:
    """The laws wired together: outputs in order, the right-hand side, the switches."""

    def __init__(self, parts: dict[str, _Component], order: list[tuple[str, str]]) -> None:
        self.parts = parts
        consumers: dict[tuple[str, str], list[tuple[str, str]]] = {}
        for c, part in parts.items():
            for variable, source in part.inputs.items():
                if source is not None:
                    consumers.setdefault(source, []).append((c, variable))
        # An input no connection feeds is 0; a fed one is NaN until its source is
        # evaluated, so that a law reading what its feedthrough does not declare shows.
        self._blank = {c: {i: (0.0 if source is None else math.nan)
                           for i, source in part.inputs.items()}
                       for c, part in parts.items()}
        self._plan: list[_Step] = [(c, o, parts[c].law.output, parts[c].first, parts[c].stop,
                       tuple(consumers.get((c, o), ()))) for c, o in order]
        # The right-hand side and the events read inputs only: the outputs that feed none
        # are evaluated for the record alone.
        self._feeding: list[_Step] = [step for step in self._plan if step[5]]
        self._last: tuple[float, np.ndarray, dict[str, dict[str, float]],
                          list[float]] | None = None

    def _run(self, plan: list[_Step], t: float, states: list[float]
             ) -> tuple[list[float], dict[str, dict[str, float]]]:
        inputs = {c: blank.copy() for c, blank in self._blank.items()}
        values = []
        for c, o, output, first, stop, consumers in plan:
            value = output(o, t, states[first:stop], inputs[c])
            values.append(value)
            for dst, variable in consumers:
                inputs[dst][variable] = value
        return values, inputs

    def _evaluate(self, t: float, y: np.ndarray
                  ) -> tuple[dict[str, dict[str, float]], list[float]]:
        """Every component's inputs and the states at (t, y). Cached for the last (t, y):
        solve_ivp asks the right-hand side and each event function there in turn."""
        last = self._last
        if last is not None and last[0] == t and np.array_equal(last[1], y):
            return last[2], last[3]
        states = y.tolist()
        inputs = self._run(self._feeding, t, states)[1]
        self._last = (t, y.copy(), inputs, states)
        return inputs, states

    def evaluate(self, t: float, y: np.ndarray) -> dict[tuple[str, str], float]:
        """Every output at (t, y), by (component, output)."""
        values = self._run(self._plan, t, y.tolist())[0]
        return {(c, o): v for (c, o, *_), v in zip(self._plan, values, strict=True)}

    def local(self, part: _Component, t: float, y: np.ndarray
              ) -> tuple[list[float], dict[str, float]]:
        """A component's own states and inputs at (t, y)."""
        inputs, states = self._evaluate(t, y)
        return states[part.first:part.stop], inputs[part.name]

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        inputs, states = self._evaluate(t, y)
        dy = np.empty_like(y)
        for part in self.parts.values():
            first, stop = part.first, part.stop
            if stop > first:
                dy[first:stop] = part.law.derivatives(t, states[first:stop],
                                                      inputs[part.name])
        return dy

    def switch(self, part: _Component, name: str, t: float, y: np.ndarray) -> np.ndarray:
        own, u = self.local(part, t, y)
        after = np.array(y, dtype=float)
        after[part.first:part.stop] = part.law.switch(name, t, own, u)
        self._last = None  # the modes changed: no value computed before holds
        return after

    def switch_all(self, name: str, t: float, y: np.ndarray) -> np.ndarray:
        for part in self.parts.values():
            y = self.switch(part, name, t, y)
        return y


def _event(composed: _Composed, part: _Component, name: str,
           direction: int) -> Callable[[float, np.ndarray], float]:
    def event(t: float, y: np.ndarray) -> float:
        own, u = composed.local(part, t, y)
        return float(part.law.guard(name, t, own, u))

    event.terminal = True  # type: ignore[attr-defined]
    event.direction = direction  # type: ignore[attr-defined]
    return event

"""One plan of a coupled run (crashfmu.systems.plan) drives both masters.

The fmpy master (``crashfmu.systems.master``) interprets the plan and the C run loop
(``crashfmu.systems.fast``) executes it. Both are compared with each other bit for bit, and
each with an independent plain loop written here from docs/systems.md ("Engines and
coupling schemes"): it steps the project's native FMUs through fmpy's ``FMU2Slave`` with no
crashfmu code between the calls. All three make the same FMI calls with the same values,
so the histories are equal to the last bit: the tolerance is zero.
"""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from crashfmu.errors import InputError
from crashfmu.systems import fast, master, run
from crashfmu.systems.fast import FastInstances, run_fast
from crashfmu.systems.master import SystemInstances, run_python_master, system_fmus
from crashfmu.systems.plan import DEFAULT_SCHEME, SCHEMES, check_scheme, coupling, plan_run
from crashfmu.systems.ssp import SystemDefinition

#: The four systems the project ships.
SYSTEMS = ("BeltedOccupantOneWay", "BeltedOccupantTwoWay", "BeltAirbagOccupantOneWay",
           "BeltAirbagOccupantTwoWay")
#: The components whose outputs follow a connected input directly (docs/systems.md): the
#: restraints (the belt's tension and the bag's force follow the motion), and the occupant,
#: whose F_restraint is the sum of the restraint forces it is given, so it comes after
#: them. Belt and airbag do not feed each other: either may go first.
CHAINS = {"BeltedOccupantOneWay": ("belt", "occupant"),
          "BeltedOccupantTwoWay": ("belt", "occupant"),
          "BeltAirbagOccupantOneWay": ("belt", "airbag", "occupant"),
          "BeltAirbagOccupantTwoWay": ("belt", "airbag", "occupant")}
#: 40 ms at the systems' own 0.1 ms step: past belt take-up and airbag fire, 400 steps.
STOP = 0.04


def _plain_loop(system: SystemDefinition, fmus: dict[str, Path], chain: tuple[str, ...],
                scheme: str) -> np.ndarray:
    """The documented order, stepped with fmpy alone.

    After initialisation each feedthrough of ``chain`` is given what feeds it, in turn;
    then at every step: jacobi passes every connection from the step's start and steps all
    FMUs; resolved passes only what goes into the others, steps all FMUs, then gives each
    feedthrough in turn what feeds it now. Every value of one exchange is read before any
    is set."""
    slaves: dict[str, FMU2Slave] = {}
    kinds: dict[str, dict[str, tuple[int, str]]] = {}
    try:
        for name in system.components:
            description = read_model_description(str(fmus[name]))
            kinds[name] = {v.name: (v.valueReference, v.type)
                           for v in description.modelVariables}
            slave = FMU2Slave(guid=description.guid, unzipDirectory=extract(str(fmus[name])),
                              modelIdentifier=description.coSimulation.modelIdentifier,
                              instanceName=name)
            slave.instantiate()
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
            for parameter, value in system.bound(name).items():
                ref, kind = kinds[name][parameter]
                if kind == "Integer":
                    slave.setInteger([ref], [int(value)])
                else:
                    slave.setReal([ref], [float(value)])
            slave.exitInitializationMode()
            slaves[name] = slave

        def exchange(connections: list[tuple[tuple[str, str], tuple[str, str]]]) -> None:
            values = [slaves[a].getReal([kinds[a][av][0]])[0] for (a, av), _ in connections]
            for (_, (b, bv)), value in zip(connections, values, strict=True):
                slaves[b].setReal([kinds[b][bv][0]], [value])

        links = list(system.connections)
        into = {c: [link for link in links if link[1][0] == c] for c in chain}
        rest = [link for link in links if link[1][0] not in chain]
        columns = dict(system.record)
        h = system.step_size
        n = round(STOP / h)
        out = np.empty(n + 1, dtype=[("time", np.float64)] + [(c, np.float64)
                                                              for c in columns])

        def record(i: int, t: float) -> None:
            out["time"][i] = t
            for column, (c, v) in columns.items():
                ref, kind = kinds[c][v]
                read = slaves[c].getInteger if kind == "Integer" else slaves[c].getReal
                out[column][i] = read([ref])[0]

        for c in chain:
            exchange(into[c])
        record(0, 0.0)
        for i in range(1, n + 1):
            exchange(links if scheme == "jacobi" else rest)
            for slave in slaves.values():
                slave.doStep(currentCommunicationPoint=(i - 1) * h, communicationStepSize=h)
            if scheme == "resolved":
                for c in chain:
                    exchange(into[c])
            record(i, i * h)
        return out
    finally:
        for slave in slaves.values():
            slave.terminate()
            slave.freeInstance()


def _assert_same_bits(got: np.ndarray, want: np.ndarray, what: str) -> None:
    assert got.dtype.names == want.dtype.names, what
    for column in want.dtype.names or ():
        np.testing.assert_array_equal(got[column], want[column], err_msg=f"{what}: {column}")


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("name", SYSTEMS)
def test_both_masters_give_the_plain_loops_histories_to_the_bit(
        native_dir: Path, name: str, scheme: str) -> None:
    with system_fmus(native_dir / f"{name}.ssp") as (system, fmus):
        plain = _plain_loop(system, fmus, CHAINS[name], scheme)
        by_fmpy = run_python_master(system, fmus, stop=STOP, scheme=scheme)
        by_c = run_fast(system, fmus, stop=STOP, scheme=scheme)
    _assert_same_bits(by_fmpy, by_c, "fmpy master against the C master")
    _assert_same_bits(by_fmpy, plain, "fmpy master against the plain loop")
    _assert_same_bits(by_c, plain, "C master against the plain loop")
    # and the run did something: the belt pulled within 40 ms.
    assert np.max(plain["belt_force"]) > 1e3


def test_the_plan_orders_and_exchanges_as_documented(native_dir: Path) -> None:
    with system_fmus(native_dir / "BeltAirbagOccupantTwoWay.ssp") as (system, fmus):
        instances = SystemInstances(fmus)
        try:
            dependencies = instances.dependencies
        finally:
            instances.close()
    outputs: dict[str, list[str]] = {c: [] for c in system.components}
    links = tuple(system.connections)
    into = {c: tuple(link for link in links if link[1][0] == c) for c in system.components}
    rest = tuple(link for link in links if link[1][0] == "vehicle")
    jacobi = plan_run(system, dependencies, outputs, "jacobi")
    resolved = plan_run(system, dependencies, outputs, "resolved")
    for plan in (jacobi, resolved):
        assert set(plan.feedthrough) == {"belt", "airbag", "occupant"}
        assert plan.feedthrough[-1] == "occupant"  # after the restraints that feed it
        # the feedthroughs step last, after what feeds them
        assert plan.order == ("vehicle", *plan.feedthrough)
        assert plan.initial == tuple(into[c] for c in plan.feedthrough)
        assert plan.columns == dict(system.record)
    assert jacobi.before == (links,)
    assert jacobi.after == ()
    assert resolved.before == (rest,)
    assert resolved.after == tuple(into[c] for c in plan.feedthrough)


def _system_of(name: str, links: list[tuple[str, str]]) -> SystemDefinition:
    """A system of ``links`` ("component.variable" pairs), each component its own model
    (the plan reads only the components, connections and the dependencies given)."""
    def end(text: str) -> tuple[str, str]:
        component, _, variable = text.partition(".")
        return component, variable

    connections = tuple((end(a), end(b)) for a, b in links)
    components = {c: c for link in connections for c, _ in link}
    return SystemDefinition(name, components, {}, connections)


#: A vehicle whose a follows F_ext at once (as a Model Exchange FMU's does), a belt whose
#: force follows the motion, and an occupant written in the vehicle's frame: its a_rel
#: follows the vehicle's a it is given, its F_restraint the belt's force.
_FRAME = {"vehicle": {"x": set(), "a": {"F_ext"}},
          "belt": {"F": {"x_vehicle", "x_occupant"}},
          "occupant": {"x": set(), "a_rel": {"a_vehicle", "F_belt"},
                       "F_restraint": {"F_belt"}}}
_FRAME_LINKS = [("vehicle.x", "belt.x_vehicle"), ("occupant.x", "belt.x_occupant"),
                ("belt.F", "occupant.F_belt"), ("occupant.F_restraint", "vehicle.F_ext"),
                ("vehicle.a", "occupant.a_vehicle")]


def test_components_that_feed_each_other_on_separate_paths_are_settled_link_by_link(
        ) -> None:
    # Occupant and vehicle feed each other (F_restraint -> F_ext, a -> a_vehicle), but no
    # variable follows itself: it was refused as an algebraic loop. Each connection is
    # settled after those its source follows.
    system = _system_of("Frame", _FRAME_LINKS)
    for scheme in SCHEMES:
        plan = plan_run(system, _FRAME, {c: [] for c in system.components}, scheme)
        settled = [exchange[0] for exchange in plan.initial]
        assert all(len(exchange) == 1 for exchange in plan.initial)
        assert sorted(settled) == sorted(system.connections)  # each once: all end at a
        at = {f"{a}.{av}->{b}.{bv}": n for n, ((a, av), (b, bv)) in enumerate(settled)}
        assert at["belt.F->occupant.F_belt"] > max(at["vehicle.x->belt.x_vehicle"],
                                                   at["occupant.x->belt.x_occupant"])
        assert at["occupant.F_restraint->vehicle.F_ext"] > at["belt.F->occupant.F_belt"]
        assert at["vehicle.a->occupant.a_vehicle"] > at["occupant.F_restraint->vehicle.F_ext"]
        assert plan.after == (plan.initial if scheme == "resolved" else ())


def test_a_loop_of_variables_is_refused_naming_them() -> None:
    # A vehicle-sensitive retractor: the belt's force follows the vehicle's a, which
    # follows F_ext, which the occupant's F_restraint (the belt's force) feeds.
    deps = {**_FRAME, "belt": {"F": {"x_vehicle", "x_occupant", "a_vehicle"}}}
    system = _system_of("Retractor", [*_FRAME_LINKS[:4], ("vehicle.a", "belt.a_vehicle")])
    with pytest.raises(InputError, match=r"Retractor: the direct feedthroughs of belt, "
                                         r"occupant, vehicle form a loop \(an algebraic "
                                         r"loop: ") as refused:
        plan_run(system, deps, {c: [] for c in system.components}, "resolved")
    said = str(refused.value)
    flow = said.partition("algebraic loop: ")[2].partition(")")[0].split(" -> ")
    # In the direction the values flow: an output, the input it is connected to, an
    # output of that component that follows that input, ..., back to the first output.
    assert flow[0] == flow[-1]
    assert len(flow) == 7  # three outputs, three inputs, and back
    links = {(f"{a}.{av}", f"{b}.{bv}") for (a, av), (b, bv) in system.connections}
    for k in range(0, len(flow) - 1, 2):
        assert (flow[k], flow[k + 1]) in links, said
        component, _, variable = flow[k + 1].partition(".")
        assert variable in deps[component][flow[k + 2].partition(".")[2]], said


def test_one_default_scheme_everywhere() -> None:
    # The library's masters, the system runner (crashfmu system) and the CLI's option.
    defaults = {
        "SystemInstances.run": inspect.signature(SystemInstances.run).parameters["scheme"],
        "run_python_master": inspect.signature(run_python_master).parameters["scheme"],
        "FastInstances.run": inspect.signature(FastInstances.run).parameters["scheme"],
        "run_fast": inspect.signature(run_fast).parameters["scheme"],
    }
    assert {k: p.default for k, p in defaults.items()} == dict.fromkeys(defaults,
                                                                         DEFAULT_SCHEME)
    assert DEFAULT_SCHEME == "resolved"
    assert master.SCHEMES == fast.SCHEMES == SCHEMES == ("jacobi", "resolved")
    assert run.default_scheme("fmpy") == run.default_scheme("native") == DEFAULT_SCHEME
    # libcosim has no other scheme than Jacobi: a run on it is one, and says so.
    assert run.default_scheme("libcosim") == "jacobi"


def test_crashfmu_system_runs_the_default_scheme_and_says_so(
        native_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from crashfmu.cli import main

    ssp = native_dir / "BeltedOccupantTwoWay.ssp"
    assert main(["system", str(ssp), "--stop", "20ms", "--out", str(tmp_path)]) == 0
    said = capsys.readouterr().out
    assert f"native, {DEFAULT_SCHEME} coupling" in said, said
    assert main(["system", str(ssp), "--engine", "libcosim", "--stop", "20ms",
                 "--out", str(tmp_path / "cosim")]) == 0
    assert "libcosim, jacobi coupling" in capsys.readouterr().out


@pytest.mark.parametrize("scheme", ["gauss-seidel", "", "Jacobi"])
def test_an_unknown_scheme_is_refused_in_one_line(scheme: str) -> None:
    with pytest.raises(InputError, match=r"^scheme .* is not known; use one of jacobi, "
                                         r"resolved$"):
        check_scheme(scheme)


def test_the_scheme_is_checked_and_the_plan_made_in_one_place() -> None:
    # The masters and the runner ask the plan: no other module checks a scheme or derives
    # an order of evaluation of its own (they were three checks and two derivations).
    src = Path(__file__).parents[1] / "src" / "crashfmu"
    checks = {p.relative_to(src).as_posix() for p in src.rglob("*.py")
              if "in SCHEMES" in p.read_text(encoding="utf-8")}
    assert checks == {"systems/plan.py"}
    derives = {p.relative_to(src).as_posix() for p in src.rglob("*.py")
               if "coupling(system" in p.read_text(encoding="utf-8")}
    assert derives == {"systems/plan.py"}


@pytest.mark.parametrize("given", ["in chain order", "reversed"])
def test_a_chain_of_thousands_of_feedthroughs_is_planned_not_a_recursion_error(
        given: str) -> None:
    # The searches went one Python call deeper per component: 1200 chained components
    # (an .ssp a reviewer wrote) ended in a RecursionError traceback.
    n = 3000
    links = [(f"c{i}.y", f"c{i + 1}.u") for i in range(n)]
    system = _system_of("Chain", links if given == "in chain order" else links[::-1])
    dependencies = {f"c{i}": {"y": {"u"}} for i in range(n + 1)}
    planned = coupling(system, dependencies)
    assert planned.feedthrough == tuple(f"c{i}" for i in range(1, n + 1))
    assert [link for exchange in planned.settle for link in exchange] == [
        ((f"c{i}", "y"), (f"c{i + 1}", "u")) for i in range(n)]
    # and closed into a loop, it is refused naming it, not a traceback
    loop = _system_of("Ring", [*links, (f"c{n}.y", "c0.u")])
    with pytest.raises(InputError, match=r"Ring: the direct feedthroughs of c0, c1, .* form "
                                         r"a loop \(an algebraic loop: c0\.y -> c1\.u -> "):
        coupling(loop, {**dependencies, "c0": {"y": {"u"}}})

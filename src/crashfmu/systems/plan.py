"""One plan of a coupled run: made once from a system and its FMUs' dependencies, then
interpreted by the fmpy master (``crashfmu.systems.master``) and executed by the C run loop
(``crashfmu.systems.fast``).

A plan says, by component and variable name:

* ``order``: the components in the order they step (the feedthroughs last, in the order
  their feedthroughs chain);
* ``initial``: the exchanges after initialisation, before the first record (one a
  feedthrough, or one a connection where two feedthroughs feed each other on separate
  paths, ``Coupling.settle``);
* ``before`` and ``after``: the exchanges before and after every step;
* ``columns``: what is recorded after ``time``.

One exchange is a tuple of connections whose values are all read before any is set (setting
a feedthrough's inputs first would change what it outputs within the same exchange).

Coupling schemes (``scheme``):

* ``"jacobi"``: every FMU steps from the values exchanged at the step's start, then the
  outputs are passed on. This is what libcosim, fmpy's ``simulate_ssp`` and the other
  engines do (libcosim has no other). An output that depends directly on its FMU's inputs
  (the belt's tension) is then, at t + h, still the one of the inputs at t: one step late.
* ``"resolved"`` (the default, ``DEFAULT_SCHEME``): the FMUs with such a direct feedthrough
  (``Coupling.feedthrough``) are given the others' new outputs after every step, in the
  order their feedthroughs chain, so that what they output at t + h follows the state at
  t + h. Every other FMU steps with the values of the step's start. The feedthrough is
  resolved in the order of evaluation, at no extra FMU call.

Under both schemes the feedthroughs are given what feeds them after initialisation, so the
first record (t = 0) is of a consistent state.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from ..errors import InputError
from .ssp import SystemDefinition

__all__ = ["DEFAULT_SCHEME", "SCHEMES", "Connection", "Coupling", "Exchange", "SystemPlan",
           "check_scheme", "coupling", "plan_run", "record_columns"]

SCHEMES = ("jacobi", "resolved")

#: The scheme of every run that names none (library, studies, ``crashfmu system``): about
#: three times as accurate as Jacobi at the same cost (docs/systems.md, the coupling error
#: against the step). libcosim runs Jacobi only, so a run on libcosim is Jacobi and says so.
DEFAULT_SCHEME = "resolved"

Connection = tuple[tuple[str, str], tuple[str, str]]
#: One exchange: its connections' values are all read, then all set.
Exchange = tuple[Connection, ...]


def check_scheme(scheme: str) -> str:
    """``scheme`` if it is one of ``SCHEMES``; InputError naming those allowed."""
    if scheme not in SCHEMES:
        raise InputError(f"scheme {scheme!r} is not known; use one of {', '.join(SCHEMES)}")
    return scheme


def record_columns(system: SystemDefinition, outputs: dict[str, list[str]]
                   ) -> dict[str, tuple[str, str]]:
    """The columns a run of ``system`` records after ``time``: the system's own list, or,
    if it has none, every output of every component (``outputs``: component -> names) as
    ``component.variable``."""
    if system.record:
        return dict(system.record)
    return {f"{c}.{name}": (c, name) for c in system.components for name in outputs[c]}


@dataclass(frozen=True)
class Coupling:
    """The order of evaluation of a system, from its connections and the FMUs' direct
    dependencies.

    ``feedthrough``: the components with an output that depends directly on a connected
    input, in the order their feedthroughs chain (a component before those it feeds,
    where no two feed each other). ``into``: for each of them, the connections that end
    at it; ``rest``: all others. ``settle``: the exchanges that give the feedthroughs what
    feeds them, in turn: one a component (``into``, in ``feedthrough``'s order), or, where
    any two components feed each other on separate paths (no variable in a loop), one a
    connection for the whole system, in the order their variables chain.
    """

    feedthrough: tuple[str, ...]
    into: dict[str, Exchange]
    rest: Exchange
    settle: tuple[Exchange, ...] = ()


def coupling(system: SystemDefinition, dependencies: dict[str, dict[str, set[str]]]
             ) -> Coupling:
    """The system's ``Coupling``; ``dependencies``: for each component, each output's
    direct inputs (``crashfmu.fmu.host.direct_dependencies``).

    Raises InputError (a ValueError) for a loop of direct feedthroughs (an algebraic loop:
    an output that depends, through connections and other FMUs' feedthroughs, on itself),
    which a fixed order of evaluation cannot resolve, naming the variables in it.
    """
    def drives_output(c: str, variable: str) -> bool:  # an input some output follows
        return any(variable in deps for deps in dependencies[c].values())

    through = {b for (_, _), (b, bv) in system.connections if drives_output(b, bv)}
    settling = [link for link in system.connections if link[1][0] in through]
    chained = _connection_chain(system, dependencies, settling)
    # A feeds B when a connection from an output of A that follows A's inputs ends at an
    # input of B that B's outputs follow: A must see its new inputs before B reads it.
    feeds = {(a, b) for (a, av), (b, bv) in system.connections
             if a in through and dependencies[a].get(av) and drives_output(b, bv)}
    # Each component's upstream ones, in name order. The searches below keep their own
    # stacks: a chain of a thousand components went a thousand calls deep, past Python's
    # recursion limit (a RecursionError, not a refusal).
    upstream: dict[str, list[str]] = {}
    for a, b in sorted(feeds):
        upstream.setdefault(b, []).append(a)
    order: list[str] = []
    placed: set[str] = set()
    visiting: set[str] = set()

    def visit(start: str) -> bool:  # False: start is in a loop of components
        """Place ``start`` after every component upstream of it, depth first."""
        if start in placed:
            return True
        visiting.add(start)
        stack = [(start, iter(upstream.get(start, ())))]
        while stack:
            c, ups = stack[-1]
            for up in ups:
                if up in placed:
                    continue
                if up in visiting:
                    return False
                visiting.add(up)
                stack.append((up, iter(upstream.get(up, ()))))
                break
            else:  # every one upstream of c placed: c comes next
                stack.pop()
                visiting.discard(c)
                placed.add(c)
                order.append(c)
        return True

    whole = all(visit(c) for c in system.components if c in through)
    rest = tuple(link for link in system.connections if link[1][0] not in through)
    if not whole:
        # Components that feed each other on separate paths (an occupant's a_rel follows
        # the vehicle's a, and the vehicle's a its F_ext, which the occupant's F_restraint
        # feeds): no order of components settles them, the order of connections does.
        order = list(dict.fromkeys(link[1][0] for link in chained))
        into = {c: tuple(link for link in settling if link[1][0] == c) for c in order}
        return Coupling(tuple(order), into, rest, tuple((link,) for link in chained))
    into = {c: tuple(link for link in settling if link[1][0] == c) for c in order}
    return Coupling(tuple(order), into, rest, tuple(into[c] for c in order))


def _loop(system: SystemDefinition, output: tuple[str, str],
          path: list[tuple[tuple[str, str], str]]) -> InputError:
    """The refusal of an algebraic loop: ``output`` met again on the search's ``path``
    (each output and the input of its own it follows, fed by the next one's output)."""
    loop = path[[out for out, _ in path].index(output):]
    # In the direction the values flow: the output, the input it feeds, the output that
    # follows that input, ..., back to the output.
    flow = [f"{output[0]}.{output[1]}"]
    for (c, name), variable in reversed(loop):
        flow += [f"{c}.{variable}", f"{c}.{name}"]
    return InputError(f"{system.name}: the direct feedthroughs of "
                      f"{', '.join(sorted({c for (c, _), _ in loop}))} form a loop (an "
                      f"algebraic loop: {' -> '.join(flow)}), which no order of "
                      f"evaluation resolves")


def _connection_chain(system: SystemDefinition, dependencies: dict[str, dict[str, set[str]]],
                      settling: list[Connection]) -> list[Connection]:
    """``settling`` in an order where each connection comes after those that set an input
    its source output follows, directly or through other feedthroughs; InputError naming
    the variables of a loop where no such order exists."""
    # (SystemDefinition refuses a second connection into one input)
    into_input = {link[1]: link for link in system.connections}
    order: list[Connection] = []
    state: dict[tuple[str, str], int] = {}  # an output: 1 being visited, 2 placed
    # The path of the search: each output and the input of its own it follows, fed by the
    # next one's output.
    Step = tuple[tuple[str, str], str]

    placed: set[Connection] = set()
    settles = set(settling)  # (a list's membership is a search: a long chain's square)

    def place(link: Connection) -> None:
        if link in settles and link not in placed:
            placed.add(link)
            order.append(link)

    def follows(output: tuple[str, str]) -> Iterator[str]:
        return iter(sorted(dependencies.get(output[0], {}).get(output[1], ())))

    def visit(start: tuple[str, str]) -> None:
        """Place, depth first, every settling connection into an input ``start`` follows,
        before ``start``'s own (a stack of its own: see ``coupling``)."""
        if state.get(start) == 2:
            return
        state[start] = 1
        # Each frame: an output, the inputs it follows still to look at, and the input
        # looked at now (the path of the search, for a loop's message).
        stack: list[list[Any]] = [[start, follows(start), "", None]]
        while stack:
            frame = stack[-1]
            output = frame[0]
            for variable in frame[1]:
                link = into_input.get((output[0], variable))
                if link is None:  # an input nothing feeds
                    continue
                frame[2], frame[3] = variable, link
                source = link[0]
                if state.get(source) == 2:
                    place(link)
                    continue
                if state.get(source) == 1:
                    path: list[Step] = [(f[0], f[2]) for f in stack]
                    raise _loop(system, source, path)
                state[source] = 1
                stack.append([source, follows(source), "", None])
                break
            else:  # every input it follows settled: so is the output
                stack.pop()
                state[output] = 2
                if stack:
                    place(stack[-1][3])

    for link in settling:
        visit(link[0])
        if link not in placed:
            placed.add(link)
            order.append(link)
    return order


@dataclass(frozen=True)
class SystemPlan:
    """What a coupled run does, by component and variable name (see the module's text).

    ``scheme``: the coupling scheme it was made for; ``feedthrough``: the components whose
    outputs follow their inputs directly, in chain order; ``order``: the stepping order;
    ``initial``, ``before``, ``after``: the exchanges after initialisation, before every
    step and after every step, each exchanged in turn; ``columns``: column name ->
    (component, variable), recorded after ``time`` at every communication point.
    """

    scheme: str
    feedthrough: tuple[str, ...]
    order: tuple[str, ...]
    initial: tuple[Exchange, ...]
    before: tuple[Exchange, ...]
    after: tuple[Exchange, ...]
    columns: dict[str, tuple[str, str]]


def plan_run(system: SystemDefinition, dependencies: dict[str, dict[str, set[str]]],
             outputs: dict[str, list[str]], scheme: str = DEFAULT_SCHEME) -> SystemPlan:
    """The plan of a run of ``system`` under ``scheme``.

    ``dependencies``: for each component, each output's direct inputs; ``outputs``: each
    component's outputs, in its model description's order (recorded when the system lists
    no columns). InputError for an unknown scheme or an algebraic loop.
    """
    check_scheme(scheme)
    flow = coupling(system, dependencies)
    settle = flow.settle  # chain order
    if scheme == "jacobi":
        before: tuple[Exchange, ...] = (tuple(system.connections),)
        after: tuple[Exchange, ...] = ()
    else:
        before, after = (flow.rest,), settle  # the feedthroughs follow the state at t + h
    # Feedthroughs step last: their doStep reads the inputs they were last given.
    order = tuple(c for c in system.components if c not in flow.feedthrough)
    return SystemPlan(scheme=scheme, feedthrough=flow.feedthrough,
                      order=order + flow.feedthrough, initial=settle, before=before,
                      after=after, columns=record_columns(system, outputs))

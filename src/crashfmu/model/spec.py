"""What a model is, as data: its parameters, inputs, outputs, calculated parameters and
internal state, each with its unit and description (``ModelSpec``).

Each model of crashfmu states its spec once, in its physics module (``parameters.SPEC``
for CrashPulse, ``occupant.SPEC``, ``belt.SPEC``). Everything else reads it from there: the
slaves register their variables from it, the builds write the model description and the C
tables from it, the command line takes its option names, units and ranges from it, and
studies and systems check names against it (``crashfmu.registry`` lists the models).

Standard library only: this module is bundled into the FMUs.
"""

from __future__ import annotations

import ast
import difflib
import math
from dataclasses import dataclass, field
from typing import Any

from .errors import InputError

__all__ = [
    "G_STANDARD",
    "ROLES",
    "UNITS",
    "Calculated",
    "ModelSpec",
    "Parameter",
    "Signal",
    "allowed",
    "check_fields",
    "check_finite",
    "check_parameter",
    "close_match",
    "format_bound",
    "out_of_range_message",
]

#: Standard gravity [m/s^2] (ISO 80000-3), used to express decelerations in g.
G_STANDARD = 9.80665

#: What each unit is in SI base units (exponents of kg, m, s, rad), for model descriptions.
UNITS: dict[str, dict[str, int]] = {
    "1": {}, "kg": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2}, "N": {"kg": 1, "m": 1, "s": -2}, "N/m": {"kg": 1, "s": -2},
    "rad/s": {"rad": 1, "s": -1}, "N.s/m": {"kg": 1, "s": -1},
}

_INF = math.inf

#: What a model may be in a system (``ModelSpec.role``); "" for none of these.
ROLES = ("vehicle", "occupant", "restraint", "")


def format_bound(bound: float) -> str:
    """A range bound as the messages write it: ``0``, ``1e+06``, ``inf``."""
    if math.isinf(bound):
        return "inf" if bound > 0 else "-inf"
    return f"{bound:g}"


@dataclass(frozen=True)
class Parameter:
    """One model parameter: what it is, its unit and the values it may take.

    ``low``/``high`` bound the allowed values; ``low_open``/``high_open`` say whether the
    bound itself is excluded. Every value must also be finite. ``label`` is the name people
    read on a study's figures and summary (``Impact speed``); "" for none (the name with
    its underscores as spaces is shown).
    """

    name: str
    unit: str
    default: float
    low: float
    high: float
    low_open: bool
    high_open: bool
    description: str
    label: str = ""

    @property
    def allowed(self) -> str:
        """The allowed range written as an interval, e.g. ``(0, 1]``."""
        left = "(" if self.low_open else "["
        right = ")" if self.high_open else "]"
        return f"{left}{format_bound(self.low)}, {format_bound(self.high)}{right}"

    def contains(self, value: float) -> bool:
        """True when ``value`` is finite and inside the allowed range."""
        return bool(allowed(self, value))


def allowed(p: Parameter, values: Any) -> Any:
    """Which of ``values`` parameter ``p`` allows: a bool for a number, a boolean array for
    a numpy array (the one range check, for one case and for a million).

    Written with comparisons only, so it needs no numpy and raises no floating-point
    warning: NaN compares false with everything, so it is never allowed.
    """
    finite = (values > -_INF) & (values < _INF)
    above = values > p.low if p.low_open else values >= p.low
    below = values < p.high if p.high_open else values <= p.high
    return finite & above & below


@dataclass(frozen=True)
class Signal:
    """An input, output or internal variable of a model: name, unit, description.

    ``attribute`` names the physics object's attribute behind the variable where it is not
    the variable's own name; ``integer`` marks an Integer variable (a phase code). ``body``
    names the body of an occupant whose motion an output is (``"chest"`` on the torso's
    x, v and a): a system's metrics and figure find the bodies by it, and name their
    metrics after it (``chest_excursion``); "" for none.
    """

    name: str
    unit: str
    description: str
    integer: bool = False
    attribute: str = ""
    body: str = ""


#: What a calculated parameter's formula may use: names, numbers, + - * / and brackets.
#: The same text is valid Python and valid C, so both builds compute it alike.
_FORMULA_NODES = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Name, ast.Load, ast.Constant,
                  ast.Add, ast.Sub, ast.Mult, ast.Div, ast.USub)


@dataclass(frozen=True)
class Calculated:
    """A calculated parameter: fixed once the parameters are, given by ``formula``.

    The formula is an arithmetic expression of the model's parameters, earlier calculated
    parameters and ``pi``, with ``+ - * /`` and brackets only: the Python physics evaluates
    it (``evaluate``) and the native build writes it into C as it stands.
    """

    name: str
    unit: str
    formula: str
    description: str
    code: Any = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        tree = ast.parse(self.formula, mode="eval")
        for node in ast.walk(tree):
            if not isinstance(node, _FORMULA_NODES) or (
                    isinstance(node, ast.Constant) and not isinstance(node.value, float)):
                raise InputError(f"calculated parameter {self.name}: {self.formula!r} may use "
                                 f"names, float numbers (2.0, not 2), + - * / and brackets "
                                 f"only, so that it reads the same in Python and in C")
        object.__setattr__(self, "code", compile(tree, f"<{self.name}>", "eval"))

    @property
    def names(self) -> set[str]:
        """The names the formula uses (parameters, calculated parameters, ``pi``)."""
        return {n.id for n in ast.walk(ast.parse(self.formula, mode="eval"))
                if isinstance(n, ast.Name)}

    def evaluate(self, values: Any) -> Any:
        """The formula's value, names looked up in ``values`` (a mapping; floats or numpy
        arrays alike)."""
        return eval(self.code, {"__builtins__": {}, "pi": math.pi}, values)


@dataclass(frozen=True)
class ModelSpec:
    """Everything the world outside a model's physics knows of it.

    Variables are declared, and get their value references, in this order: parameters,
    inputs, outputs, local state, calculated parameters. ``feedthrough`` names, for each
    output that depends directly on inputs, those inputs (others depend on none).

    ``role`` says what the model is in a system, one of ``ROLES``: ``vehicle`` (drives the
    others with its motion), ``occupant`` (the mass the restraints hold, whose energy a
    system's metrics share out) or ``restraint`` (a force between vehicle and occupant);
    "" for a model that is none of these (a test rig).
    """

    name: str
    description: str
    parameters: dict[str, Parameter]
    inputs: dict[str, Signal]
    outputs: dict[str, Signal]
    locals: dict[str, Signal] = field(default_factory=dict)
    calculated: dict[str, Calculated] = field(default_factory=dict)
    feedthrough: dict[str, tuple[str, ...]] = field(default_factory=dict)
    stop_time: float = 0.15
    step_size: float = 1e-4
    role: str = ""

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise InputError(f"{self.name}: role {self.role!r} is not one of "
                             f"{', '.join(repr(r) for r in ROLES)}")
        seen: set[str] = set()
        for table in self.tables():
            for name in table:
                if name in seen:
                    raise InputError(f"{self.name}: the variable {name} is declared twice")
                seen.add(name)
        for output, inputs in self.feedthrough.items():
            if output not in self.outputs or not set(inputs) <= set(self.inputs):
                raise InputError(f"{self.name}: feedthrough {output} <- {inputs} names an "
                                 f"output or input it does not have")
        known = set(self.parameters) | set(self.calculated) | {"pi"}
        for c in self.calculated.values():
            if not c.names <= known:
                raise InputError(f"{self.name}: {c.name} = {c.formula} uses "
                                 f"{sorted(c.names - known)}, which the model does not have")
        self.evaluation_order()  # refuses a formula that depends on itself

    def tables(self) -> tuple[dict[str, Any], ...]:
        """The variable tables, in the order of declaration."""
        return (self.parameters, self.inputs, self.outputs, self.locals, self.calculated)

    def variable(self, name: str) -> Parameter | Signal | Calculated:
        """Any variable of the model by name; KeyError (with the close match) if none."""
        for table in self.tables():
            if name in table:
                return table[name]
        raise KeyError(f"{name}: {self.name} has no such variable"
                       f"{close_match(name, [n for t in self.tables() for n in t])}")

    def unit_of(self, name: str) -> str:
        """The unit of a variable by name."""
        return self.variable(name).unit

    def evaluation_order(self) -> list[str]:
        """The calculated parameters in an order where each formula uses only parameters
        and those before it."""
        order: list[str] = []

        def visit(name: str, path: tuple[str, ...]) -> None:
            if name in order or name not in self.calculated:
                return
            if name in path:
                raise InputError(f"{self.name}: the formulas of {' -> '.join(path)} -> "
                                 f"{name} depend on themselves")
            for used in sorted(self.calculated[name].names):
                visit(used, (*path, name))
            order.append(name)

        for name in self.calculated:
            visit(name, ())
        return order

    def calculate(self, values: dict[str, Any]) -> dict[str, Any]:
        """Every calculated parameter from parameter values (floats or arrays)."""
        scope = dict(values)
        for name in self.evaluation_order():
            scope[name] = self.calculated[name].evaluate(scope)
        return {name: scope[name] for name in self.calculated}

    def parameter(self, name: str) -> Parameter:
        """A parameter by name; ValueError naming the model and the close match if none."""
        try:
            return self.parameters[name]
        except KeyError:
            raise InputError(f"{name}: no such parameter of {self.name}"
                             f"{close_match(name, self.parameters)}; its parameters are "
                             f"{', '.join(self.parameters)}") from None


def close_match(name: str, known: Any) -> str:
    """``"; did you mean speed?"`` for a likely misspelling of one of ``known``, else ""."""
    found = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return f"; did you mean {found[0]}?" if found else ""


def out_of_range_message(name: str, value: object, table: dict[str, Parameter]) -> str:
    """The one wording of a refused parameter: name, value and what is allowed."""
    p = table[name]
    unit = "" if p.unit == "1" else f" {p.unit}"
    return (f"{name} = {value!r}{unit} is not allowed: {name} ({p.description}) "
            f"must be a finite number in {p.allowed}{unit}")


def check_parameter(name: str, value: object, table: dict[str, Parameter]) -> float:
    """Return ``value`` as a float if it is allowed for parameter ``name`` of ``table``.

    Raises
    ------
    InputError
        (a ValueError) naming the parameter, the value and the allowed range.
    """
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(out_of_range_message(name, value, table)) from None
    if not table[name].contains(number):
        raise InputError(out_of_range_message(name, value, table))
    return number


def check_fields(owner: Any, table: dict[str, Parameter]) -> None:
    """Check every parameter field of a frozen dataclass against ``table`` and store it
    back as a float (the validated parameter classes of the models call it on creation).

    Raises ValueError for the first value that is not allowed, in ``check_parameter``'s
    words.
    """
    for name in table:
        object.__setattr__(owner, name, check_parameter(name, getattr(owner, name), table))


def check_finite(name: str, value: object, unit: str) -> float:
    """Return ``value`` as a float if it is a finite number, else raise ValueError."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        number = math.nan
    if not math.isfinite(number):
        raise InputError(f"{name} = {value!r} {unit} is not allowed: "
                         f"{name} must be a finite number")
    return number

"""Pulse studies: a TOML file that says which model, which parameters vary, which metrics.

```toml
model = "CrashPulse"            # or "closed-form", or a system: "BeltedOccupantTwoWay.ssp"
metrics = ["peak_deceleration", "t_max", "delta_v", "olc"]
step = 1e-4                     # communication step for FMU models [s]
backend = "native"              # which build runs: "native" (C, stepped by the C run loop;
                                # the default where a C compiler is found) or "python"
stop = 0.15                     # end of each run [s] (default: 1.5 t_end, or the system's)
[fixed]
mass = 1300.0
[vary]                          # a full grid over the listed values ...
speed = [8.0, 10.0, 12.0]
e = { from = 0.05, to = 0.5, steps = 10 }
# [design]                      # ... or a Latin-hypercube / random design over ranges:
# kind = "lhs"                  #   "lhs" or "random"
# samples = 500
# seed = 1
[derive]                        # parameters that follow from others (optional)
x_max = { stiffness = 8.0e5 }   # x_max = v sqrt(m / k): one stiffness at every speed
e = "paper"                     # the paper's e(v) fit at each case's speed; outside its
                                # 10-50 km/h a case fails ("paper-clamped": the nearest end)
```

Values are SI (kg, m/s, m, s). Parameters of a system are named ``component.param``. A
case is one set of parameter values; its id is a hash of those values, so a rerun knows
which cases it has already stored.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Study", "case_id", "case_ids", "load_study"]

MODELS = ("CrashPulse", "closed-form")
#: Which build of the FMUs a study runs: native C (the C run loop) or pythonfmu (fmpy).
BACKENDS = ("native", "python")


def default_backend() -> str:
    """``native`` where a C compiler is found, else ``python``."""
    from ..fmu.native import find_compiler

    try:
        find_compiler()
    except RuntimeError:
        return "python"
    return "native"


@dataclass(frozen=True)
class Study:
    """A parsed study file (see the module's notes)."""

    path: Path
    model: str
    metrics: tuple[str, ...]
    step: float
    stop: float | None
    fixed: dict[str, float]
    vary: dict[str, list[float]]
    design: dict[str, Any] = field(default_factory=dict)
    derive: dict[str, Any] = field(default_factory=dict)
    text: str = ""
    backend: str = "python"  #: which build runs (``BACKENDS``); load_study's default differs

    @property
    def is_system(self) -> bool:
        return self.model.endswith(".ssp")

    def fingerprint(self) -> str:
        """What makes two studies the same study: the file's parsed content."""
        content = {"model": self.model, "metrics": self.metrics, "step": self.step,
                   "stop": self.stop, "fixed": self.fixed, "vary": self.vary,
                   "design": self.design, "derive": self.derive}
        if self.backend != "python":  # the studies stored before there was a choice ran it
            content["backend"] = self.backend
        return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()

    def varied(self) -> list[str]:
        return list(self.vary)

    def cases_columns(self) -> list[str]:
        """The parameter columns of the results: fixed, varied, then derived."""
        names = [*self.fixed, *self.vary, *self.derive]
        return list(dict.fromkeys(names))

    def cases(self) -> list[dict[str, Any]]:
        """Every case as a dict of its values (the rows of ``columns``); a case that cannot
        run carries the reason under ``__error__`` and fails with it when it runs."""
        columns, why = self.columns()
        names = list(columns)
        rows: list[dict[str, Any]] = []
        for i, reason in enumerate(why):
            row: dict[str, Any] = {n: float(columns[n][i]) for n in names}
            if reason:
                row["__error__"] = reason
            rows.append(row)
        return rows

    def columns(self) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Every case as columns of values (the same cases, in the same order, as
        ``cases``), and for each case the reason it cannot run ("" if it can)."""
        names = list(self.vary)
        if self.design:
            points = _design(self.design, self.vary)
            grid = {n: np.array([p[n] for p in points]) for n in names}
        else:
            mesh = np.meshgrid(*(np.asarray(self.vary[n]) for n in names), indexing="ij")
            grid = {n: m.ravel() for n, m in zip(names, mesh, strict=True)}
        size = len(next(iter(grid.values())))
        columns = {**{k: np.full(size, float(v)) for k, v in self.fixed.items()}, **grid}
        why = np.full(size, "", dtype=object)
        speed_name = "vehicle.speed" if self.is_system else "speed"
        mass_name = "vehicle.mass" if self.is_system else "mass"
        for name, rule in self.derive.items():
            if isinstance(rule, dict) and "stiffness" in rule:
                columns[name] = columns[speed_name] * np.sqrt(columns[mass_name]
                                                              / float(rule["stiffness"]))
            elif rule in ("paper", "paper-clamped"):
                from ..restitution import PAPER_FIT_RANGE_KMH, paper_restitution

                kmh = columns[speed_name] * 3.6
                columns[name] = paper_restitution(kmh, "clamp")
                if rule == "paper":
                    low, high = PAPER_FIT_RANGE_KMH
                    outside = (kmh < low) | (kmh > high)
                    columns[name] = np.where(outside, np.nan, columns[name])
                    for i in np.flatnonzero(outside):
                        why[i] = (f"speed = {kmh[i]:g} km/h is outside the paper's e(v) "
                                  f"fit, which crashfmu uses from {low:g} to {high:g} km/h; "
                                  f"{name} = \"paper-clamped\" holds its end values")
        return columns, why


def _design(design: dict[str, Any], ranges: dict[str, list[float]]) -> list[dict[str, float]]:
    kind = design.get("kind", "lhs")
    samples = int(design.get("samples", 100))
    rng = np.random.default_rng(int(design.get("seed", 0)))
    names = list(ranges)
    lows = np.array([min(ranges[n]) for n in names])
    highs = np.array([max(ranges[n]) for n in names])
    if kind == "lhs":
        from scipy.stats import qmc

        unit = qmc.LatinHypercube(d=len(names), seed=rng).random(samples)
    elif kind == "random":
        unit = rng.random((samples, len(names)))
    else:
        raise ValueError(f"[design] kind = {kind!r} is not known: use 'lhs' or 'random'")
    values = lows + unit * (highs - lows)
    return [dict(zip(names, map(float, row), strict=True)) for row in values]


def _values(name: str, spec: Any) -> list[float]:
    if isinstance(spec, list) and spec:
        return [float(v) for v in spec]
    if isinstance(spec, dict) and {"from", "to"} <= set(spec):
        steps = int(spec.get("steps", 2))
        if steps < 1:
            raise ValueError(f"[vary] {name}: steps must be 1 or more")
        return [float(v) for v in np.linspace(float(spec["from"]), float(spec["to"]), steps)]
    raise ValueError(f"[vary] {name} = {spec!r}: give a list of values, or "
                     f"{{ from = ..., to = ..., steps = ... }}")


def load_study(path: str | Path) -> Study:
    """Read and check a study file. Raises ValueError naming the file and what is wrong."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
        data = tomllib.loads(text)
    except FileNotFoundError:
        raise ValueError(f"{path}: no such study file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"{path}: cannot be read ({error})") from None
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not a valid TOML study file ({error})") from None
    model = str(data.get("model", "CrashPulse"))
    if model not in MODELS and not model.endswith(".ssp"):
        raise ValueError(f"{path}: model = {model!r} is not known: use CrashPulse, "
                         f"closed-form, or a system such as BeltedOccupantTwoWay.ssp")
    metrics = data.get("metrics")
    if not (isinstance(metrics, list) and metrics and all(isinstance(m, str) for m in metrics)):
        raise ValueError(f"{path}: metrics must be a list of metric names, e.g. "
                         f"[\"peak_deceleration\", \"olc\"]")
    vary = {name: _values(name, spec) for name, spec in data.get("vary", {}).items()}
    if not vary:
        raise ValueError(f"{path}: [vary] names no parameter to vary")
    step = float(data.get("step", 1e-4))
    if not (step > 0 and math.isfinite(step)):
        raise ValueError(f"{path}: step = {step!r} s must be a finite number > 0")
    stop = data.get("stop")
    if model == "closed-form" and "backend" in data:
        raise ValueError(f"{path}: backend = {data['backend']!r} does not apply: the closed "
                         f"form runs no FMU (leave it out, or name an FMU model)")
    backend = str(data.get("backend", default_backend()))
    if backend not in BACKENDS:
        raise ValueError(f"{path}: backend = {backend!r} is not known: use "
                         f"{' or '.join(repr(b) for b in BACKENDS)}")
    return Study(path=path, model=model, metrics=tuple(metrics), step=step,
                 stop=None if stop is None else float(stop),
                 fixed={k: float(v) for k, v in data.get("fixed", {}).items()},
                 vary=vary, design=dict(data.get("design", {})),
                 derive=dict(data.get("derive", {})), text=text,
                 backend=backend if model != "closed-form" else "python")


_MASK = (1 << 64) - 1


def case_ids(columns: dict[str, np.ndarray]) -> np.ndarray:
    """Stable 64-bit ids of cases given as columns of parameter values (one per case).

    The names in sorted order and the bits of each value go through splitmix64, so the
    same values always give the same id, in any process, vectorised over a million cases.
    """
    names = sorted(columns)
    size = len(next(iter(columns.values()))) if columns else 0
    h = np.full(size, np.uint64(0x9E3779B97F4A7C15), dtype=np.uint64)
    with np.errstate(over="ignore"):
        for name in names:
            salt = int.from_bytes(hashlib.sha256(name.encode()).digest()[:8], "little")
            bits = np.ascontiguousarray(columns[name], dtype=np.float64).view(np.uint64)
            h = _splitmix(h ^ bits ^ np.uint64(salt))
    return h


def _splitmix(x: np.ndarray) -> np.ndarray:
    x = x + np.uint64(0x9E3779B97F4A7C15)
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


def case_id(case: dict[str, Any]) -> int:
    """The id of one case (see ``case_ids``)."""
    clean = {k: np.array([float(v)]) for k, v in case.items() if not k.startswith("__")}
    return int(case_ids(clean)[0])

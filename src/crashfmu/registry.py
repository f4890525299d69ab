"""The registry of crashfmu's models: the one place that lists them.

Each entry joins a model's spec (its variables, units and ranges, stated once in its
physics module) to its folder: the physics, the pythonfmu slave, the C model file and the
README with the equations, side by side. The builds, the command line, the systems and the
studies look models up here by name; nothing else names a model.

Adding a model is one folder and one entry (``CONTRIBUTING.md`` gives the steps): its
physics is ``<model>_physics.py`` in its folder, loaded by ``model_in`` from there (and
bundled into its FMU beside ``crashfmu.model``), so this module imports no model's module.
Two models keep their physics in ``crashfmu.model``, because the library itself is built
on it: CrashPulse (``parameters``, ``dynamics``: the paper's vehicle, which the closed
form, the harness and ``crashfmu.CrashParameters`` use) and MeasuredPulse
(``measured_pulse``: its table's codec, which the FMU builds, the sled systems and the
studies call to write and check a measured record), and LawCrash (``law_crash``: its loading
curve's codec, which ``crashfmu.fmu.vehicle_law`` calls to build the FMU of a fitted law,
and the stepper built on CrashPulse's crossing of the unloading). A model made outside the
project (a test's, a user's) is added at run time with ``register``.
"""

from __future__ import annotations

import hashlib
import importlib.util
import sys
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

from .model import law_crash, measured_pulse, parameters
from .model.errors import InputError
from .model.spec import ModelSpec, Parameter, close_match
from .units import kind_of_unit

__all__ = ["MODELS", "ModelEntry", "entry", "folder_path", "load_physics", "model_in",
           "physics_module", "register", "sources_root", "system_sources"]

_PACKAGE = Path(__file__).resolve().parent


def sources_root(root: str) -> Path:
    """A sources folder (``fmu_src/`` or ``system_models/``) of the checkout, or its copy
    inside a wheel (``crashfmu/_fmu_src/``)."""
    for candidate in (_PACKAGE.parents[1] / root, _PACKAGE / f"_{root}"):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"the FMU sources ({root}/) were not found beside the package")


def folder_path(folder: str | Path) -> Path:
    """A model's folder on this machine: absolute, or relative to the project's sources
    (``system_models/belt``, in the checkout or the wheel)."""
    if Path(folder).is_absolute():
        return Path(folder)
    root, _, rest = str(folder).partition("/")
    return sources_root(root) / rest


@dataclass(frozen=True)
class ModelEntry:
    """One model: its spec and where its sources live.

    ``folder`` is relative to the project's sources (``fmu_src/crashpulse``) or absolute;
    it holds the slave script ``slave``, the C model file ``c_file`` (None: no native
    build) and ``README.md``. ``physics`` names the folder's physics module (``belt_physics.py``),
    bundled into the FMU beside ``crashfmu.model`` (``model_in`` makes such an entry);
    None: the physics is in ``crashfmu.model`` (CrashPulse's and MeasuredPulse's, which
    the library itself uses). ``events``: the C model file tells its events
    (``model_do_step_to_event``), so that its FMI 3.0 build returns early at them.
    ``law`` names the folder's law file (``belt_law.py``): the model's equations in
    continuous time, written without its FMU's code, that the monolithic check
    (``crashfmu.verify.monolithic``) composes into one ODE; None: no law, so no system with
    this model has that check.
    ``conformance`` names the folder's conformance script (``belt_conformance.py``): it
    writes the model's case (``<Model>_in.csv``, ``<Model>_out.csv``) from an independent
    computation and holds the conformance tests' tables for the model (the values they set
    and what the outputs must then be; CONTRIBUTING.md, "How to add a model").
    ``resources``: files every build of the model puts into its FMU's ``resources/``
    folder, as (name, bytes) pairs (MeasuredPulse's record; ``dataclasses.replace`` gives
    an entry with other ones, as ``crashfmu.fmu.measured_pulse.build_measured_pulse``
    does).
    """

    spec: ModelSpec
    folder: str | Path
    slave: str
    c_file: str | None = None
    physics: str | None = None
    events: bool = False
    law: str | None = None
    conformance: str | None = None
    resources: tuple[tuple[str, bytes], ...] = field(default=(), repr=False)
    #: Model Exchange: the C model file implements its hooks (fmu_src/core/crashfmu_model.h)
    #: for these continuous states (spec variables, in the hooks' order) and event
    #: indicators (name, description: FMI 3.0 declares each as a variable); its native
    #: builds then carry Model Exchange beside Co-Simulation (crashfmu.fmu.exchange).
    #: Either may be empty (Contact has no state, the occupants no indicator); both ():
    #: Co-Simulation only.
    states: tuple[str, ...] = ()
    event_indicators: tuple[tuple[str, str], ...] = ()
    #: Model Exchange's time events: the C model file also implements
    #: ``model_next_time_event`` (times fixed in advance at which its law changes, such as
    #: a firing time), which the event updates hand to the host. False: none.
    time_events: bool = False

    @property
    def stiffness_from_crush(self) -> bool:
        """Its spec derives the stiffness ``k`` from mass, speed and ``x_max`` (the paper's
        Eq 5, k = m v^2 / x_max^2): a changed speed or mass changes its structure unless
        x_max follows (``systems.run.held_structure``, ``studies.study.structure_notes``)."""
        return "k" in self.spec.calculated and {"mass", "speed", "x_max"} <= set(
            self.spec.parameters)

    @property
    def name(self) -> str:
        return self.spec.name

    def path(self) -> Path:
        """The model's folder on this machine."""
        return folder_path(self.folder)

    @property
    def package(self) -> str:
        """The name ``crashfmu.model`` travels under inside this model's FMU. Each FMU has
        its own: Python caches a module by name for the whole host process, so two FMUs
        sharing one would run whichever copy came first."""
        return f"crashfmu_{self.name.lower()}_model"

    @property
    def kit(self) -> str:
        """The name the slave kit travels under inside this model's FMU (see ``package``)."""
        return f"crashfmu_{self.name.lower()}_kit"

    def kinds(self) -> dict[str, str]:
        """The quantity kind of each parameter (length, speed, force, ...), from its unit:
        what the command line accepts units for."""
        return {name: kind_of_unit(p.unit) for name, p in self.spec.parameters.items()}


def entry(name: str) -> ModelEntry:
    """A registered model by name; ValueError with the close match if there is none."""
    try:
        return MODELS[name]
    except KeyError:
        raise InputError(f"{name}: no such model{close_match(name, MODELS)}; the models are "
                         f"{', '.join(MODELS)}") from None


def register(model: ModelEntry) -> ModelEntry:
    """Add a model to the registry (a model of a test or a user, in a folder of its own).

    Raises
    ------
    InputError
        For a name already taken by another model, or a physics file named as a module of
        ``crashfmu.model`` (its FMU bundles the file beside them, so it would replace one).
    """
    if model.name in MODELS and MODELS[model.name] != model:
        raise InputError(f"a model named {model.name} is already registered; the models are "
                         f"{', '.join(MODELS)}")
    if model.physics and Path(model.physics).stem in _model_modules():
        raise InputError(f"{model.physics}: a model's physics file may not be named as a "
                         f"module of crashfmu.model ({', '.join(sorted(_model_modules()))}), "
                         f"which its FMU carries beside it; rename it")
    MODELS[model.name] = model
    return model


def _model_modules() -> set[str]:
    """The module names of ``crashfmu.model`` (what a model's FMU bundles)."""
    return {p.stem for p in (_PACKAGE / "model").glob("*.py")}


def load_physics(path: str | Path) -> ModelSpec:
    """The ``SPEC`` of a physics module kept in a model's own folder.

    The module is loaded inside ``crashfmu.model``, so that it imports the spec classes
    relatively (``from .spec import ModelSpec``) here and inside its FMU alike, but under a
    private name made of its stem and its path (``crashfmu.model._physics_spring_1a2b3c4d``):
    a user's ``parameters.py`` must not replace ``crashfmu.model.parameters`` in this
    process, nor one user's ``spring.py`` another's. Each call loads the file anew.
    """
    path = Path(path)
    name = _physics_name(path)
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise InputError(f"{path}: cannot be loaded as a Python module (a .py file is "
                         f"needed)")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    found = getattr(module, "SPEC", None)
    if not isinstance(found, ModelSpec):
        raise InputError(f"{path}: has no SPEC (a crashfmu.model.spec.ModelSpec)")
    return found


def _physics_name(path: Path) -> str:
    """The private module name a physics file is loaded under (see ``load_physics``)."""
    tag = hashlib.sha256(str(path.resolve()).encode()).hexdigest()[:8]
    stem = "".join(c if c.isalnum() else "_" for c in path.stem)
    return f"crashfmu.model._physics_{stem}_{tag}"


def physics_module(model: str | ModelEntry) -> ModuleType:
    """The physics module of a model that keeps it in its folder (``physics``): its model
    class, parameter class and tables, as the registry loaded them (the classes its
    ``SPEC`` was made with). A library or a test reaches the physics through this, never
    by a module name.

    Raises
    ------
    InputError
        For a model whose physics is in ``crashfmu.model`` (import that module instead).
    """
    source = model if isinstance(model, ModelEntry) else entry(model)
    if source.physics is None:
        raise InputError(f"{source.name} keeps its physics in crashfmu.model, not in its "
                         f"folder: import it from there")
    path = source.path() / source.physics
    loaded = sys.modules.get(_physics_name(path))
    if loaded is None:  # an entry made without load_physics (its spec from elsewhere)
        load_physics(path)
        loaded = sys.modules[_physics_name(path)]
    return loaded


def model_in(folder: str | Path, physics: str, slave: str, c_file: str | None = None,
             **fields: Any) -> ModelEntry:
    """An entry whose physics lives in its own folder: its ``SPEC`` loaded from
    ``folder / physics`` (``load_physics``); ``fields`` are ``ModelEntry``'s others."""
    return ModelEntry(load_physics(folder_path(folder) / physics), folder, slave, c_file,
                      physics=physics, **fields)


#: The project's models, by name.
MODELS: dict[str, ModelEntry] = {
    e.name: e
    for e in (
        ModelEntry(parameters.SPEC, "fmu_src/crashpulse", "crashpulse_slave.py",
                   "crashpulse_model.c", events=True, law="crashpulse_law.py",
                   conformance="crashpulse_conformance.py", states=("x", "v"),
                   event_indicators=(
                       ("indicator_contact", "event indicator of contact: v while "
                        "loading (the turn), the spring's extension x - x_peak (1 - e^2) "
                        "while unloading (separation) or free (re-contact)"),
                       ("indicator_reload", "event indicator of reloading: x_peak - x "
                        "while unloading, 1 otherwise"))),
        model_in("system_models/occupant", "occupant_physics.py", "occupant_slave.py",
                 "occupant_model.c", law="occupant_law.py",
                 conformance="occupant_conformance.py", states=("x", "v")),
        model_in("system_models/belt", "belt_physics.py", "belt_slave.py", "belt_model.c",
                 law="belt_law.py", conformance="belt_conformance.py", states=("payout",),
                 event_indicators=(
                     ("indicator_pull", "event indicator of the belt pulling: min(s, k s + "
                      "c d'), rising through 0 where the slack is taken up"),
                     ("indicator_limit", "event indicator of the load limiter: k s + c d' "
                      "- load_limit, rising through 0 at yield, falling at hold (d' while "
                      "yielding without a damper)")),
                 time_events=True),
        model_in("system_models/airbag", "airbag_physics.py", "airbag_slave.py",
                 "airbag_model.c", law="airbag_law.py", conformance="airbag_conformance.py",
                 event_indicators=(
                     ("indicator_contact", "event indicator of contact: min(p, k p + c p'), "
                      "rising through 0 where the occupant meets the bag"),
                     ("indicator_vent", "event indicator of the vents: k p + c p' - "
                      "vent_force, rising through 0 where they take over")),
                 time_events=True),
        model_in("system_models/torso_pelvis_occupant", "torso_pelvis_occupant_physics.py",
                 "torso_pelvis_occupant_slave.py", "torso_pelvis_occupant_model.c",
                 law="torso_pelvis_occupant_law.py",
                 conformance="torso_pelvis_occupant_conformance.py",
                 states=("x_torso", "v_torso", "x_pelvis", "v_pelvis")),
        model_in("system_models/contact", "contact_physics.py", "contact_slave.py",
                 "contact_model.c", law="contact_law.py",
                 conformance="contact_conformance.py",
                 event_indicators=(
                     ("indicator_gap", "event indicator of contact: the penetration "
                      "x_body - x_vehicle - gap, rising through 0 where the gap closes, "
                      "falling where it opens"),
                     ("indicator_push", "event indicator of pushing: the law stiffness p "
                      "+ damping p' while in contact (p > 0), 1 otherwise"),
                     ("indicator_limit", "event indicator of crushing: force_limit - "
                      "(stiffness p + damping p') while in contact, 1 otherwise"))),
        ModelEntry(measured_pulse.SPEC, "system_models/measured_pulse",
                   "measured_pulse_slave.py", "measured_pulse_model.c",
                   law="measured_pulse_law.py", conformance="measured_pulse_conformance.py",
                   resources=((measured_pulse.TABLE_RESOURCE,
                               measured_pulse.encode_table(measured_pulse.DEFAULT_TABLE)),),
                   # Model Exchange with no state event: each sample time is a time event.
                   states=("x", "v"), time_events=True),
        ModelEntry(law_crash.SPEC, "system_models/law_crash", "law_crash_slave.py",
                   "law_crash_model.c", events=True, law="law_crash_law.py",
                   conformance="law_crash_conformance.py",
                   resources=((law_crash.CURVE_RESOURCE,
                               law_crash.encode_table(law_crash.LawTable())),),
                   states=("x", "v"),
                   event_indicators=(
                       ("indicator_contact", "event indicator of contact: v while "
                        "loading (the turn), the unloading line's extension x - x_peak + "
                        "L(x_peak) / k_unload while unloading (separation) or free "
                        "(re-contact)"),
                       ("indicator_reload", "event indicator of reloading: x_peak - x "
                        "while unloading, 1 otherwise"),
                       ("indicator_knee", "event indicator of the loading curve's knees: "
                        "the crush left to the present piece's end while loading, 1 "
                        "otherwise (and on the last piece)"))),
    )
}


def system_sources() -> list[Path]:
    """The systems' TOML sources in ``system_models/systems/``."""
    return sorted((sources_root("system_models") / "systems").glob("*.toml"))


def parameter_table(model: str) -> dict[str, Parameter]:
    """The parameters of a registered model."""
    return entry(model).spec.parameters

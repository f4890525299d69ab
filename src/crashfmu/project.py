"""Building the whole project: every registered model's FMU and every system.

Above both ``crashfmu.fmu`` (one model's FMU) and ``crashfmu.systems`` (SSP archives and
container FMUs of those FMUs), which therefore know nothing of each other's builds.
"""

from __future__ import annotations

from collections.abc import Generator
from concurrent.futures import ThreadPoolExecutor
from contextlib import closing
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import InputError
from .fmu.build import build_fmu
from .fmu.choices import BACKENDS, OLD_BACKEND_NAMES, backend_named
from .registry import MODELS, sources_root, system_sources
from .systems.ssp import SystemDefinition, load_system_source
from .systems.ssp_writer import write_ssp

if TYPE_CHECKING:  # numpy, imported where a pulse is read
    from .pulse.record import Pulse

__all__ = ["BACKENDS", "FMI_VERSIONS", "OLD_BACKEND_NAMES", "backend_named", "build_all",
           "build_pulse_systems", "ensure_fmus"]

#: The FMI versions the models are built for: 2.0 (the default; every backend, systems
#: too) and 3.0 (native C builds of the models).
FMI_VERSIONS = (2, 3)

_PACKAGE = Path(__file__).resolve().parent


def build_all(out_dir: str | Path, backend: str = "python",
              fmi_version: int = 2) -> list[Path]:
    """Build every registered model into ``out_dir`` (pythonfmu, or native C with
    ``backend="native"``), and every system of ``system_models/systems/`` as an SSP 1.0 archive
    of those FMUs beside them (and as one container FMU where its source asks for one);
    returns their paths.

    ``fmi_version=3`` builds every model with a C file as an FMI 3.0 co-simulation FMU
    instead (native only; no systems, as SSP 1.0 covers FMI 1.0 and 2.0 only).
    """
    backend = backend_named(backend)
    if fmi_version not in FMI_VERSIONS:
        raise InputError(f"FMI version {fmi_version!r} is not known; use one of "
                         f"{', '.join(map(str, FMI_VERSIONS))}")
    if fmi_version == 3:
        if backend != "native":
            raise InputError(f"backend {backend!r} does not build FMI 3.0: the FMI 3.0 "
                             f"builds are native C ones (--backend native)")
        from .fmu.native3 import build_natives3

        return build_natives3([name for name, e in MODELS.items() if e.c_file], out_dir)
    out = Path(out_dir)
    with ThreadPoolExecutor(max_workers=1) as aside:
        runloop = None
        if backend == "native":
            # (From compiler_cache, not fmu.runloop: that imports numpy, 0.1-0.2 s that
            # would come before this compiler starts.)
            from .fmu.compiler_cache import runloop_library

            # The C run loop that hosts the models is compiled by the same compiler, now
            # rather than at the first run (it is cached by the version of its source),
            # first, on the core that is free while the systems are read (a thread that
            # waits on its compiler), then beside the models' compilers.
            runloop = aside.submit(runloop_library)
        systems = [load_system_source(source) for source in system_sources()]
        if backend == "native":
            from .fmu.native import build_natives_each

            names = [name for name, e in MODELS.items() if e.c_file]
            # All at once: the compilers of every model run side by side, and each FMU
            # comes as soon as it is written, the models of the container FMUs first, so
            # that the systems are written while the compilers go on with the rest.
            built: Generator[tuple[str, Path], None, None] = build_natives_each(
                _wanted_first(names, systems), out)
        else:
            names = list(MODELS)
            built = ((name, build_fmu(name, out)) for name in names)
        # A system of a model that this backend does not build is left out.
        buildable = [s for s in systems if set(s.components.values()) <= set(names)]
        fmus: dict[str, Path] = {}
        archives: dict[str, list[Path]] = {}
        with closing(built):  # a refused system: the compilers running end, no other starts
            for name, path in built:
                fmus[name] = path
                for system in buildable:
                    if (system.name not in archives
                            and set(system.components.values()) <= set(fmus)):
                        archives[system.name] = _system_archives(system, fmus, out)
        if runloop is not None:
            runloop.result()
    return [*(fmus[name] for name in names),
            *(path for system in buildable for path in archives[system.name])]


def _wanted_first(models: list[str], systems: list[SystemDefinition]) -> list[str]:
    """``models`` in the order their systems want them: those of the systems with a
    container FMU first (the longest work on the built FMUs), then of the other systems,
    then the rest."""
    order: dict[str, None] = {}
    for system in sorted(systems, key=lambda s: not s.container):  # (a stable sort)
        wanted = {m for m in system.components.values() if m in models}
        order |= dict.fromkeys(sorted(wanted, key=models.index))
    return [*order, *(m for m in models if m not in order)]


def _system_archives(system: SystemDefinition, fmus: dict[str, Path], out: Path) -> list[Path]:
    """A system's SSP archive of ``fmus`` in ``out``, and its container FMU where its source
    asks for one."""
    paths = [write_ssp(system, fmus, out / f"{system.name}.ssp")]
    if system.container:
        from .systems.container import build_container

        components = {c: fmus[m] for c, m in system.components.items()}
        paths.append(build_container(system, components, out / f"{system.name}.fmu"))
    return paths


def ensure_fmus(out_dir: str | Path, backend: str = "python") -> dict[str, Path]:
    """Every FMU and system in ``out_dir`` by its name (``CrashPulse``, ...,
    ``BeltedOccupantTwoWay.ssp``), all built again (by ``backend``, see ``build_all``) if
    any is missing or older than the sources."""
    backend = backend_named(backend)
    out = Path(out_dir)
    sources = [*(_PACKAGE / "model").glob("*.py"), *(_PACKAGE / "systems").glob("*.py"),
               *sources_root("fmu_src").rglob("*"), *sources_root("system_models").rglob("*")]
    newest = max(p.stat().st_mtime for p in sources if p.is_file())
    built = [name for name, e in MODELS.items() if backend == "python" or e.c_file]
    wanted = [out / f"{name}.fmu" for name in built] + [
        out / f"{load_system_source(source).name}.ssp" for source in system_sources()]
    # A symbolic link in the folder counts as missing: the study would otherwise read its
    # target (anywhere on disk) as its FMU. The rebuild replaces it (``write_archive``).
    if any(p.is_symlink() or not p.is_file() or p.stat().st_mtime < newest for p in wanted):
        build_all(out, backend)
    return {p.stem if p.suffix == ".fmu" else p.name: p
            for p in sorted(out.glob("*.fmu")) + sorted(out.glob("*.ssp"))}


def build_pulse_systems(pulse: Pulse, out_dir: str | Path, *, backend: str = "python",
                        fmi_version: int = 2, cfc: int | None = None,
                        speed: float | None = None, mass: float | None = None) -> list[Path]:
    """The MeasuredPulse FMU of ``pulse`` (``crashfmu.fmu.measured_pulse``) and, for FMI
    2.0, every shipped one-way system with it as its vehicle (``<System>MeasuredPulse.ssp``,
    ``crashfmu.systems.measured_pulse.with_measured_pulse``) and the FMUs of their other
    models, into ``out_dir``; returns their paths.

    Raises InputError as ``build_measured_pulse``.
    """
    from .fmu.measured_pulse import build_measured_pulse, measured_pulse_entry
    from .model.measured_pulse import SPEC, TABLE_RESOURCE, decode_table
    from .systems.measured_pulse import one_way_systems, with_measured_pulse

    backend = backend_named(backend)
    fmu = build_measured_pulse(pulse, out_dir, backend=backend, fmi_version=fmi_version,
                               cfc=cfc, speed=speed, mass=mass)
    if fmi_version != 2:  # SSP 1.0 covers FMI 1.0 and 2.0 only
        return [fmu]
    source = measured_pulse_entry(pulse, cfc=cfc, speed=speed, mass=mass)
    table = decode_table(dict(source.resources)[TABLE_RESOURCE], TABLE_RESOURCE)
    systems = [with_measured_pulse(s, table) for s in one_way_systems()]
    models = sorted({m for s in systems for m in s.components.values()} - {SPEC.name})
    if backend == "native":
        from .fmu.native import build_natives

        built = dict(zip(models, build_natives(models, out_dir), strict=True))
    else:
        built = {m: build_fmu(m, out_dir) for m in models}
    fmus = {**built, SPEC.name: fmu}
    ssps = [write_ssp(s, fmus, Path(out_dir) / f"{s.name}.ssp") for s in systems]
    return [fmu, *built.values(), *ssps]

"""Hosting one FMU instance step by step through fmpy's ``FMU2Slave``.

For coupling loops written in Python (the project's co-simulation master, an occupant model
pushing back through ``F_ext``), state save and restore, and tests: variables by name, the
FMU's log messages collected, its declared output dependencies, and fmpy's exceptions left
as they are so that a caller sees the FMI status.
"""

from __future__ import annotations

import contextlib
import shutil
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import FmuRefused, InputError
from ..model.spec import close_match

if TYPE_CHECKING:
    from xml.etree.ElementTree import Element

__all__ = ["FmuInstance", "LogMessage", "dependencies_in", "direct_dependencies",
           "model_description_of", "refused_call"]

_STATUS = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")


def model_description_of(fmu: str | Path, who: str) -> Any:
    """fmpy's ``read_model_description`` of the .fmu at ``fmu``, read from its bytes in memory;
    InputError, one line naming ``who`` (the component or the model), for a description
    fmpy refuses (another tool's FMU: the first problem, and how many more).

    fmpy opens modelDescription.xml inside the zip and leaves it open; when it then refuses
    the description (a ValidationError), the error's traceback keeps that member, and with
    it the .fmu's file handle, alive until the garbage collector breaks the cycle, at a
    moment nobody chose (a ResourceWarning in whatever runs next). From a BytesIO nothing
    of the file stays open, refused or not.
    """
    import io

    from fmpy import read_model_description
    from fmpy.model_description import ValidationError

    try:
        return read_model_description(io.BytesIO(Path(fmu).read_bytes()))
    except ValidationError as error:
        problems = [str(p).strip() for p in error.problems] or ["(no detail)"]
    except (IndexError, KeyError, ValueError, TypeError, AttributeError) as error:
        # fmpy indexes and converts what its schema check let through (an Unknown's
        # index past the last variable, a dependency of no variable): a traceback before
        problems = [f"fmpy cannot read it ({type(error).__name__}: {error})"]
    except Exception as error:  # noqa: BLE001 (fmpy refuses a description in a bare Exception)
        problems = [str(error).strip() or type(error).__name__]
    from ..archive import fmu_description

    version = fmu_description(Path(fmu), str(fmu)).get("fmiVersion", "")
    more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
    raise InputError(f"{who}: {Path(fmu).name} is not a valid FMI {version} FMU: "
                     f"{problems[0]}{more}")


class LogMessage(tuple[str, str, str]):
    """(status, category, text) of one message the FMU logged."""

    __slots__ = ()

    @property
    def status(self) -> str:
        return self[0]

    @property
    def text(self) -> str:
        return self[2]


class FmuInstance:
    """One co-simulation instance of an FMU, driven by the caller.

    Parameters
    ----------
    fmu : path of the .fmu file.
    instance_name : name given to the instance (and shown in its log messages).
    unzip_directory : an extracted copy to reuse (several instances may share one);
        by default the FMU is extracted into a temporary folder removed by ``close``.
    """

    def __init__(self, fmu: str | Path, instance_name: str = "instance",
                 unzip_directory: str | Path | None = None) -> None:
        from fmpy import extract
        from fmpy.fmi2 import FMU2Slave

        from ..archive import fmu_description

        # Member names, sizes and the model identifier (fmpy loads the binary it names)
        # checked before fmpy reads or unpacks anything: InputError for a hostile FMU.
        fmu_description(Path(fmu), str(fmu))
        self.model_description = model_description_of(fmu, instance_name)
        self.name = instance_name
        self._owns_directory = unzip_directory is None
        self.unzip_directory = str(unzip_directory or extract(str(fmu)))
        self._check_binary(fmu, instance_name)
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self.messages: list[LogMessage] = []
        #: fmpy's wrapper of the instance, for hot loops that call it directly.
        self.slave = self._slave = FMU2Slave(
            guid=self.model_description.guid, unzipDirectory=self.unzip_directory,
            modelIdentifier=self.model_description.coSimulation.modelIdentifier,
            instanceName=instance_name)
        self._callbacks = self._make_callbacks()
        try:
            self._slave.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception:  # noqa: BLE001 (fmpy: a bare Exception, "Failed to instantiate model")
            # (a GUID that is not the binary's was that Exception's traceback, where the C
            # run loop says the FMU's own words)
            with contextlib.suppress(Exception):
                self._slave.freeLibrary()
            if self._owns_directory:
                shutil.rmtree(self.unzip_directory, ignore_errors=True)
            said = self.errors_since(0)
            raise FmuRefused(f"{instance_name}: fmi2Instantiate failed"
                             + (f": {said[-1]}" if said else " (the FMU logged no reason)"),
                             component=instance_name, call="fmi2Instantiate") from None
        self.time = 0.0

    def _check_binary(self, fmu: str | Path, instance_name: str) -> None:
        """Refuse, in one line, an FMU without a co-simulation binary for this platform
        (another tool's, built for another system, or a model description alone): fmpy
        raises a bare Exception for it, which would escape as a traceback."""
        from fmpy import platform, sharedLibraryExtension

        if self.model_description.coSimulation is None:
            raise InputError(f"{instance_name}: {Path(fmu).name} is no co-simulation FMU "
                             f"(its model description declares no CoSimulation)")
        identifier = self.model_description.coSimulation.modelIdentifier
        binary = Path(self.unzip_directory, "binaries", platform,
                      identifier + sharedLibraryExtension)
        if binary.is_file():
            return
        if self._owns_directory:
            shutil.rmtree(self.unzip_directory, ignore_errors=True)
        raise InputError(f"{instance_name}: {Path(fmu).name} has no binary for this "
                         f"platform (binaries/{platform}/{identifier}"
                         f"{sharedLibraryExtension}); it cannot run here")

    def _make_callbacks(self) -> Any:
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        def log(_env: Any, _name: bytes, status: int, category: bytes, text: bytes) -> None:
            self.messages.append(LogMessage((
                _STATUS[status] if 0 <= status < len(_STATUS) else str(status),
                (category or b"").decode("utf-8", "replace"),
                (text or b"").decode("utf-8", "replace"))))

        callbacks = fmi2CallbackFunctions()
        # Our logger, with no printf proxy: fmpy's addLoggerProxy keeps one logger for the
        # whole process, so every FMU's messages later went to this instance's callback,
        # and once the instance was gone, fmpy.simulate_fmu segfaulted when it logged.
        # pythonfmu hands over finished messages, so there is nothing to format anyway.
        callbacks.logger = fmi2CallbackLoggerTYPE(log)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        return callbacks

    # ------------------------------------------------------------------ variables
    def _refs(self, names: list[str] | tuple[str, ...]) -> list[int]:
        try:
            return [self.variables[n].valueReference for n in names]
        except KeyError as missing:
            raise InputError(f"{self.name} has no variable {missing}"
                             f"{close_match(str(missing.args[0]), self.variables)}; it "
                             f"has: {', '.join(self.variables)}") from None

    def ref(self, name: str) -> int:
        """The value reference of a variable by name (ValueError naming what it has)."""
        return self._refs([name])[0]

    def unit(self, name: str) -> str:
        """The unit a variable declares ("" if none)."""
        variable = self.variables[name]
        declared = variable.declaredType.unit if variable.declaredType is not None else None
        return str(variable.unit or declared or "")

    def errors_since(self, start: int) -> list[str]:
        """What the FMU logged at ERROR or FATAL since message number ``start``."""
        return [m.text for m in self.messages[start:] if m.status in ("ERROR", "FATAL")]

    def set(self, **values: float | str) -> None:
        """Set values by name, each through its variable's type: Real, Integer and
        Enumeration (an int), Boolean (0/1 or a bool), String (a text). InputError for a
        value the variable cannot take (a text for a number, a fraction for an Integer)."""
        for name, value in values.items():
            ref = self._refs([name])
            kind = str(self.variables[name].type)
            if (kind == "String") != isinstance(value, str):
                raise InputError(f"{self.name}.{name} is {kind}: it cannot be set to "
                                 f"{value!r}" + (" (a text)" if kind == "String" else ""))
            if kind == "String":
                self._slave.setString(ref, [str(value)])
            elif kind in ("Integer", "Enumeration", "Boolean"):
                number = float(value)
                if number != int(number):
                    raise InputError(f"{self.name}.{name} is {kind}: it cannot be set to "
                                     f"{value!r}, which is not a whole number")
                if kind == "Boolean":
                    if number not in (0.0, 1.0):
                        raise InputError(f"{self.name}.{name} is Boolean: it takes 0 or 1 "
                                         f"(false or true), not {value!r}")
                    self._slave.setBoolean(ref, [bool(number)])
                else:
                    self._slave.setInteger(ref, [int(number)])
            else:
                self._slave.setReal(ref, [float(value)])

    def get(self, *names: str) -> dict[str, float]:
        """Values by name (Real and Integer variables)."""
        reals = [n for n in names if self.variables[n].type == "Real"] if names else []
        integers = [n for n in names if n not in reals]
        out: dict[str, float] = {}
        if reals:
            out.update(zip(reals, self._slave.getReal(self._refs(reals)), strict=True))
        if integers:
            out.update(zip(integers, self._slave.getInteger(self._refs(integers)),
                           strict=True))
        return {n: out[n] for n in names}

    # ------------------------------------------------------------------ life cycle
    def initialize(self, start_time: float = 0.0, **parameters: float | str) -> None:
        """Set parameters (by name) and pass through initialisation mode."""
        self._slave.setupExperiment(startTime=start_time)
        self._slave.enterInitializationMode()
        self.set(**parameters)
        self._slave.exitInitializationMode()
        self.time = start_time

    def initialize_checked(self, values: dict[str, float] | dict[str, float | str]) -> None:
        """``initialize`` with ``values``, and ``FmuRefused`` quoting the FMU when it
        refused any of them: the call that failed (the native build fails it, and fmpy
        raises), or fmi2ExitInitializationMode, where the pythonfmu build checks its
        parameters and only logs a refusal."""
        heard = len(self.messages)
        try:
            self.initialize(**values)
        except Exception as error:
            call = refused_call(error)
            if call is None:
                raise
            raise self.refused(call, heard) from None
        said = self.errors_since(heard)
        if said:
            raise FmuRefused(f"{self.name}: {said[-1]}", component=self.name,
                             call="fmi2ExitInitializationMode")

    def refused(self, call: str, heard: int = 0, rows: int = 0) -> FmuRefused:
        """The ``FmuRefused`` for ``call`` refused by this instance: its last ERROR or
        FATAL message since message number ``heard``, else that the call failed."""
        said = self.errors_since(heard)
        message = said[-1] if said else f"{call} failed"
        return FmuRefused(f"{self.name}: {message}", component=self.name, call=call,
                          rows=rows)

    def step(self, h: float) -> None:
        """One communication step of ``h`` seconds (fmpy raises on a failed status)."""
        self._slave.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
        self.time += h

    def reset(self) -> None:
        """fmi2Reset: back to the state right after instantiation."""
        self._slave.reset()
        self.time = 0.0

    # ------------------------------------------------------------------ FMU state
    def get_state(self) -> tuple[Any, float]:
        """Save the FMU state (and the host's clock) for ``set_state``."""
        return self._slave.getFMUstate(), self.time

    def set_state(self, state: tuple[Any, float]) -> None:
        """Go back to a state saved by ``get_state`` or ``deserialize``."""
        self._slave.setFMUstate(state[0])
        self.time = state[1]

    def serialize(self, state: tuple[Any, float]) -> tuple[bytes, float]:
        """The bytes of a saved state, to restore in this or another instance."""
        return bytes(self._slave.serializeFMUstate(state[0])), state[1]

    def deserialize(self, data: tuple[bytes, float]) -> tuple[Any, float]:
        """A state from ``serialize``'s bytes, for ``set_state``."""
        return self._slave.deSerializeFMUstate(data[0]), data[1]

    def close(self) -> None:
        """Terminate, free the instance and remove the extracted copy it made."""
        # A refused or failed instance may also refuse to terminate; it is freed anyway.
        with contextlib.suppress(Exception):
            self._slave.terminate()
        self._slave.freeInstance()
        if self._owns_directory:
            shutil.rmtree(self.unzip_directory, ignore_errors=True)

    def __enter__(self) -> FmuInstance:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def refused_call(error: BaseException) -> str | None:
    """The FMI function of fmpy's ``FMICallException`` (a call that returned Discard,
    Error or Fatal), e.g. ``fmi2DoStep``; None for any other exception."""
    from fmpy.fmi1 import FMICallException

    return str(error.function) if isinstance(error, FMICallException) else None


def direct_dependencies(fmu: str | Path) -> dict[str, set[str]]:
    """For each output of an FMU, the inputs it depends on directly, as its model
    description's ModelStructure declares them.

    FMI 2.0: an output whose ``dependencies`` attribute is absent depends on every input;
    an empty one, on none (fmpy reads both as none, so the XML is read here).
    """
    from ..archive import fmu_description

    return dependencies_in(fmu_description(Path(fmu)))


def dependencies_in(root: Element) -> dict[str, set[str]]:
    """``direct_dependencies`` of a model description already parsed (its root element)."""
    variables = root.findall("ModelVariables/ScalarVariable")
    inputs = {v.get("name", "") for v in variables if v.get("causality") == "input"}

    def named(index: str, what: str) -> str:
        # An index counts the ScalarVariables from 1 (xs:unsignedInt): one past the last
        # was an IndexError's traceback, "0" read the last variable without a word.
        if not (index.isascii() and index.isdigit() and 1 <= int(index) <= len(variables)):
            raise InputError(f"{root.get('modelName') or 'the FMU'}: its ModelStructure/"
                             f"Outputs has {what} {index!r}, which is no variable's index; "
                             f"an index is a whole number from 1 to {len(variables)} (its "
                             f"ScalarVariables, counted from 1)")
        return variables[int(index) - 1].get("name", "")

    found: dict[str, set[str]] = {}
    for unknown in root.iterfind("ModelStructure/Outputs/Unknown"):
        output = named(unknown.get("index", ""), "an Unknown of index")
        listed = unknown.get("dependencies")
        if listed is None:
            found[output] = set(inputs)
        else:
            found[output] = {named(i, f"a dependency of {output}") for i in listed.split()}
            found[output] &= inputs  # a state or parameter is no direct feedthrough
    return found

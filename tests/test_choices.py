"""One vocabulary (issue 28 §4): the engines, the backends, and the old names said old."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from crashfmu.errors import InputError
from crashfmu.fmu.choices import ENGINES, OLD_ENGINE_NAMES, engine_named


def test_every_engine_choice_comes_from_the_one_list() -> None:
    import argparse

    from crashfmu.cli import build_parser
    from crashfmu.fmu import simulate

    assert ENGINES == ("auto", "native", "fmpy", "libcosim")  # "auto" means "choose"
    assert set(simulate.SIMULATE_ENGINES) <= set(ENGINES)
    assert "runloop" not in simulate.SIMULATE_ENGINES  # the C run loop is "native"
    sub = next(a for a in build_parser()._actions
               if isinstance(a, argparse._SubParsersAction))
    engine = next(a for a in sub.choices["system"]._actions if a.dest == "engine")
    assert tuple(engine.choices or ()) == ENGINES
    assert engine.default == "auto"


def test_every_backend_choice_comes_from_the_one_list() -> None:
    import argparse

    from crashfmu.cli import build_parser
    from crashfmu.project import BACKENDS
    from crashfmu.studies import study_file

    assert BACKENDS == ("native", "python")
    assert study_file.BACKENDS is BACKENDS  # studies say the same names, from one place
    sub = next(a for a in build_parser()._actions
               if isinstance(a, argparse._SubParsersAction))
    backend = next(a for a in sub.choices["build"]._actions if a.dest == "backend")
    assert backend.metavar == "{native,python}"  # the old "c" is accepted, not offered


def test_an_engine_that_is_not_known_or_does_not_fit_is_refused_by_name() -> None:
    with pytest.raises(InputError, match=r"engine 'bogus' is not known; use one of auto, "
                                         r"native, fmpy, libcosim"):
        engine_named("bogus")
    with pytest.raises(InputError, match=r"engine 'libcosim' does not run one FMU; use one "
                                         r"of auto, native, fmpy"):
        engine_named("libcosim", ("auto", "native", "fmpy"), what="one FMU")


def test_the_old_engine_name_runloop_runs_native_and_says_so(native_crashpulse: Path) -> None:
    from crashfmu.fmu.simulate import simulate_crashpulse

    assert OLD_ENGINE_NAMES == {"runloop": "native"}
    with pytest.warns(DeprecationWarning, match=r"engine 'runloop' is now 'native'.*0\.3"):
        old = simulate_crashpulse(native_crashpulse, stop_time=0.01, engine="runloop")
    new = simulate_crashpulse(native_crashpulse, stop_time=0.01, engine="native")
    assert old.tobytes() == new.tobytes()  # the same engine: the same bits


def test_auto_is_a_system_engine_and_chooses_native_for_native_builds(
        native_dir: Path) -> None:
    from crashfmu.systems.run import run_system

    run = run_system(native_dir / "BeltedOccupantTwoWay.ssp", engine="auto", stop=0.01)
    assert run.engine == "native"
    with pytest.raises(InputError, match="engine 'runlop' is not known"):
        run_system(native_dir / "BeltedOccupantTwoWay.ssp", engine="runlop")


def test_the_old_backend_name_c_builds_native_and_says_so(native_dir: Path) -> None:
    from crashfmu.project import backend_named, ensure_fmus

    with pytest.warns(DeprecationWarning, match=r"backend 'c' is now 'native'.*0\.3"):
        assert backend_named("c") == "native"
    # ensure_fmus on the session's native builds: the old name finds them as they are.
    with pytest.warns(DeprecationWarning, match="backend 'c' is now 'native'"):
        found = ensure_fmus(native_dir, backend="c")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert ensure_fmus(native_dir, backend="native") == found
    with pytest.raises(InputError, match="backend 'C' is not known; use one of native, "
                                         "python"):
        backend_named("C")


@pytest.mark.slow
def test_crashfmu_build_backend_c_works_and_says_it_is_old(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from crashfmu.cli import main
    from crashfmu.fmu.runloop import is_native

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the library is given the new name: no warning
        assert main(["build", "--backend", "c", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert ("crashfmu build: note: --backend c is now --backend native; c is accepted "
            "until crashfmu 0.3") in err
    assert is_native(tmp_path / "CrashPulse.fmu")


def test_each_subcommand_lives_in_a_module_named_for_it() -> None:
    # cli/crash.py held invert, compare, demo, build and examples: each is its own now.
    import argparse

    from crashfmu.cli import build_parser

    sub = next(a for a in build_parser()._actions
               if isinstance(a, argparse._SubParsersAction))
    homes = {name: parser.get_default("run").__module__
             for name, parser in sub.choices.items()}
    expected = {name: f"crashfmu.cli.{name}" for name in homes}
    expected["metrics"] = "crashfmu.cli.pulse"  # the measured pulse's commands
    assert homes == expected


def test_the_python_master_has_its_own_name_and_the_old_one_says_so(
        native_dir: Path) -> None:
    from crashfmu.systems.master import run_fmpy, run_python_master, system_fmus

    with system_fmus(native_dir / "BeltedOccupantTwoWay.ssp") as (system, fmus):
        with pytest.warns(DeprecationWarning, match="run_fmpy is now run_python_master"):
            old = run_fmpy(system, fmus, stop=0.01)
        new = run_python_master(system, fmus, stop=0.01)
    assert old.tobytes() == new.tobytes()

"""The extras (issue 28 §8): the base install is what the FMUs, their builds and the closed
form need; each dependency only some commands need comes with an extra, and a command or
library call whose extra is missing says in one line which extra to install.

A missing package is made here with Python's documented ``sys.modules[name] = None`` (the
import system then raises ModuleNotFoundError for it, as for a package that is not there)
in a child process, one extra at a time. Chosen over a fresh venv with the base wheel
installed: it runs in seconds in the fast tier, needs no pip and no index, and takes each
extra away alone (one venv per extra would take minutes each); what a venv would add, that
the base requirements hold none of the extras' packages, is checked on pyproject.toml
below.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from crashfmu.errors import EXTRAS, CrashfmuError, MissingExtra, require_extra

ROOT = Path(__file__).parents[1]

#: A child that blocks the modules named in its first argument, then runs the CLI.
_BLOCKED_CLI = ("import sys\n"
                "for name in filter(None, sys.argv[1].split(',')):\n"
                "    sys.modules[name] = None\n"
                "from crashfmu.cli import main\n"
                "raise SystemExit(main(sys.argv[2:]))\n")


def _without(modules: tuple[str, ...], *argv: str,
             cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", _BLOCKED_CLI, ",".join(modules), *argv],
                          capture_output=True, text=True, check=False, cwd=cwd, timeout=600)


def _every_extra() -> tuple[str, ...]:
    return tuple(m for modules in EXTRAS.values() for m in modules)


def _pyproject() -> dict[str, object]:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def _name(requirement: str) -> str:
    return re.split(r"[\[<>=!~;\s]", requirement, maxsplit=1)[0].lower()


# -- pyproject.toml ----------------------------------------------------------------------------

def test_the_base_requirements_hold_no_package_of_an_extra() -> None:
    project = _pyproject()["project"]
    assert isinstance(project, dict)
    base = {_name(r) for r in project["dependencies"]}
    optional = project["optional-dependencies"]
    for extra in EXTRAS:  # every extra crashfmu.errors knows is declared, and is no base
        names = {_name(r) for r in optional[extra]}
        assert names, extra
        assert not names & base, (extra, names & base)
    assert optional["all"] == [f"crashfmu[{','.join(EXTRAS)}]"]
    assert "crashfmu[all]" in optional["test"]  # dev.sh and .ci/run install .[test]
    # The packages each extra brings are what the code guards: dask[distributed] brings
    # distributed, libcosimpy is imported as libcosimpy, and so on.
    imported = {m.lower() for modules in EXTRAS.values() for m in modules}  # SALib
    declared = {_name(r) for extra in EXTRAS for r in optional[extra]} | {"distributed"}
    assert imported == declared


def test_the_lowest_versions_cover_the_base_and_every_extra() -> None:
    # .ci/lowest-versions.txt pins each floor of pyproject.toml (./dev.sh test-lowest
    # installs .[test] under it, so every extra is there at its lowest version too).
    project = _pyproject()["project"]
    assert isinstance(project, dict)
    pins = dict(re.findall(r"^([\w-]+)==(\S+)", (ROOT / ".ci" / "lowest-versions.txt")
                           .read_text(encoding="utf-8"), re.MULTILINE))
    runtime = [*project["dependencies"],
               *(r for extra in EXTRAS for r in project["optional-dependencies"][extra])]
    for requirement in runtime:
        floor = re.search(r">=([\w.]+)", requirement)
        assert floor is not None, f"{requirement} has no lowest version"
        name = _name(requirement)
        assert pins.get(name, "").startswith(floor.group(1)), (requirement, pins.get(name))
    assert pins["distributed"] == pins["dask"]  # dask[distributed] brings its own twin


# -- the base install --------------------------------------------------------------------------

def test_the_base_commands_need_no_extra(tmp_path: Path) -> None:
    # invert (the closed form) and build (every FMU, system and container) with every
    # extra's module missing.
    done = _without(_every_extra(), "invert", "--json")
    assert done.returncode == 0, done.stderr
    assert '"t_end"' in done.stdout or "t_end" in done.stdout
    done = _without(_every_extra(), "build", "--out", str(tmp_path / "build"))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "build" / "CrashPulse.fmu").is_file()


# -- a missing extra, said in one line ---------------------------------------------------------

def _refused(done: subprocess.CompletedProcess[str], command: str, extra: str) -> None:
    assert done.returncode == 1, (done.returncode, done.stderr)
    assert "Traceback" not in done.stderr, done.stderr
    (line,) = done.stderr.splitlines()
    assert line.startswith(f"crashfmu {command}: "), line
    assert line.endswith(f"pip install 'crashfmu[{extra}]'"), line


@pytest.mark.parametrize("module", EXTRAS["studies"])
def test_sweep_without_the_studies_extra_says_so(tmp_path: Path, module: str) -> None:
    done = _without((module,), "sweep", str(ROOT / "studies" / "restitution_over_speed.toml"),
                    "--out", str(tmp_path / "study"))
    _refused(done, "sweep", "studies")
    assert f"needs {module}," in done.stderr
    assert not (tmp_path / "study").exists()  # stopped before it started


def test_fetch_without_the_fetch_extra_says_so(tmp_path: Path) -> None:
    done = _without(("requests",), "fetch", "nhtsa", "10146", "--base-url", "http://127.0.0.1:9/")
    _refused(done, "fetch", "fetch")


def test_demo_without_the_libcosim_extra_says_so_before_building(tmp_path: Path) -> None:
    done = _without(("libcosimpy",), "demo", "--out", str(tmp_path / "demo"))
    _refused(done, "demo", "libcosim")
    assert not list((tmp_path / "demo").rglob("*.fmu"))  # nothing built, then thrown away


def test_the_libcosim_engine_without_its_extra_says_so(fmu_dir: Path) -> None:
    ssp = fmu_dir / "BeltedOccupantTwoWay.ssp"
    done = _without(("libcosimpy",), "system", str(ssp), "--engine", "libcosim")
    _refused(done, "system", "libcosim")
    # The other engines need no extra.
    done = _without(("libcosimpy",), "system", str(ssp), "--engine", "fmpy")
    assert done.returncode == 0, done.stderr


def test_the_default_engine_without_libcosim_runs_the_python_master_and_says_so(
        fmu_dir: Path) -> None:
    # engine auto means "choose": a base install runs a system of pythonfmu builds on the
    # project's master (fmpy), the one engine it has, and the run says why, with the extra
    # that would bring libcosim; it is never refused for an engine nobody asked for.
    ssp = fmu_dir / "BeltedOccupantTwoWay.ssp"
    done = _without(("libcosimpy",), "system", str(ssp))
    assert done.returncode == 0, done.stderr
    # ... with libcosim's coupling, so that the numbers do not depend on the extra.
    assert "fmpy, jacobi coupling" in done.stdout, done.stdout
    assert "pip install 'crashfmu[libcosim]'" in done.stdout + done.stderr


def test_engine_auto_finds_libcosim_as_every_extra_is_found(
        fmu_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # engine auto asks whether libcosim is there by require_extra, the one check of an
    # extra: a libcosimpy already imported by a loader that set no module spec (as some
    # embedding and freezing tools do) is there, and runs the system. (A check of its own
    # with importlib's find_spec raised ValueError out of run_system for it.)
    import libcosimpy

    from crashfmu.systems.run import run_system

    monkeypatch.setattr(libcosimpy, "__spec__", None)
    run = run_system(fmu_dir / "BeltedOccupantTwoWay.ssp", stop=0.002)
    assert (run.engine, run.scheme) == ("libcosim", "jacobi")
    # Found, not missing: the run says libcosim ran it, and nothing of an extra to install.
    assert "engine auto: libcosim ran this system" in run.notes
    assert not [n for n in run.notes if "not installed" in n], run.notes
    assert len(run.record) == 20  # 2 ms of 0.1 ms steps, from the first step on


def test_a_library_call_without_its_extra_raises_missing_extra() -> None:
    # A library user gets the same words, as an error of crashfmu's family that is also an
    # ImportError (so ``except ImportError`` around an optional import still works).
    code = ("import sys\n"
            "sys.modules['pyarrow'] = None\n"
            "from crashfmu.errors import CrashfmuError\n"
            "try:\n"
            "    import crashfmu.studies.runner\n"
            "except ImportError as error:\n"
            "    print(type(error).__name__, isinstance(error, CrashfmuError), error)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert done.stdout.startswith("MissingExtra True crashfmu.studies (the study store) "
                                  "needs pyarrow, which is not installed"), done.stdout
    assert done.stdout.rstrip().endswith("pip install 'crashfmu[studies]'")


def test_require_extra_passes_what_is_installed_and_names_what_is_not() -> None:
    for extra in EXTRAS:  # the suite installs .[test], so every extra is here
        require_extra(extra, "this test")
    with pytest.raises(MissingExtra, match=r"^x needs no_such_module_here, which is not "
                                           r"installed; .*pip install 'crashfmu\[fetch\]'$"):
        require_extra("fetch", "x", ("no_such_module_here",))
    assert issubclass(MissingExtra, CrashfmuError)
    assert issubclass(MissingExtra, ImportError)

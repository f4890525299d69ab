"""crashfmu.fmu.cache_trust: compiled code in the cache folder is taken only from folders
and files of the user's own that nobody else may write. A reviewer planted a library at
the run loop's name (a link, then a file of another user's) and it was loaded; planted
FMU binaries were shipped in the next native build."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from crashfmu.errors import BuildError
from crashfmu.fmu import compiler_cache
from crashfmu.fmu.native import build_natives_each

#: What an attacker leaves in the cache: not a library at all, so that loading it fails
#: loudly should it ever be loaded.
PLANTED = b"planted: not crashfmu's"
#: A user other than this one (the "nobody" of Debian), for files root can hand over.
NOBODY = 65534


def _replace_with(entry: Path, how: str, tmp_path: Path) -> None:
    """Put PLANTED at ``entry``: through a link, as a file others may write, or (as root)
    as a file of another user's."""
    entry.unlink()
    if how == "link":
        elsewhere = tmp_path / "elsewhere.so"
        elsewhere.write_bytes(PLANTED)
        entry.symlink_to(elsewhere)
    else:
        entry.write_bytes(PLANTED)
        if how == "writable by others":
            entry.chmod(0o666)
        else:
            os.chown(entry, NOBODY, NOBODY)


def _ways() -> list[str]:
    ways = ["link", "writable by others"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:  # only root can give a file away
        ways.append("another user's")
    return ways


@pytest.mark.parametrize("how", _ways())
def test_a_planted_run_loop_is_compiled_anew_never_loaded(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, how: str) -> None:
    monkeypatch.setenv("CRASHFMU_CACHE", str(tmp_path / "cache"))
    target = compiler_cache._compile()
    assert target.read_bytes()[:4] == b"\x7fELF"
    _replace_with(target, how, tmp_path)
    again = compiler_cache._compile()
    assert again == target
    assert not again.is_symlink()
    assert again.read_bytes()[:4] == b"\x7fELF"  # compiled anew, the planted one replaced
    info = again.stat()
    assert info.st_uid == os.getuid()
    assert not info.st_mode & 0o002


def test_a_cache_folder_others_may_write_is_refused_naming_it(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CRASHFMU_CACHE", str(tmp_path / "cache"))
    folder = tmp_path / "cache" / "runloop"
    folder.mkdir(parents=True)
    folder.chmod(0o777)
    with pytest.raises(BuildError) as refused:
        compiler_cache._compile()
    assert str(refused.value) == (
        f"{folder}: crashfmu keeps the compiled C run loop there and loads compiled code "
        f"from it, so it must be a folder that nobody but you (or root) may write; anyone "
        f"may write it (mode drwxrwxrwx). Set CRASHFMU_CACHE to a folder of your own (or "
        f"make this one yours: chown, chmod go-w)")
    binaries = tmp_path / "cache" / "binaries"
    binaries.mkdir()
    binaries.chmod(0o757)  # writable by others alone
    with pytest.raises(BuildError, match="compiled FMU binaries there"):
        list(build_natives_each(["Occupant"], tmp_path / "out"))
    assert not list((tmp_path / "out").glob("*.fmu"))  # refused before any FMU was written


def test_a_new_cache_folder_is_the_users_alone(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    # (made with mode 0700, whatever the umask: a umask of 0 gave 0777 before)
    monkeypatch.setenv("CRASHFMU_CACHE", str(tmp_path / "cache"))
    old = os.umask(0)
    try:
        compiler_cache._compile()
    finally:
        os.umask(old)
    assert (tmp_path / "cache" / "runloop").stat().st_mode & 0o777 == 0o700


@pytest.mark.slow  # two native builds of a model, from an empty cache and from a planted one
@pytest.mark.parametrize("how", _ways())
def test_a_planted_fmu_binary_is_not_shipped(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                             how: str) -> None:
    monkeypatch.setenv("CRASHFMU_CACHE", str(tmp_path / "cache"))
    [(_, first)] = list(build_natives_each(["Occupant"], tmp_path / "first"))
    member = "binaries/linux64/Occupant.so"
    with zipfile.ZipFile(first) as archive:
        built = archive.read(member)
    # Every cached binary and object planted over: a build from them would ship PLANTED.
    entries = [p for p in (tmp_path / "cache" / "binaries").rglob("*") if p.is_file()]
    assert entries
    for entry in entries:
        _replace_with(entry, how, tmp_path)
    [(_, second)] = list(build_natives_each(["Occupant"], tmp_path / "second"))
    with zipfile.ZipFile(second) as archive:
        shipped = archive.read(member)
    assert PLANTED not in shipped
    assert shipped == built  # compiled anew: the same bytes as the first build


@pytest.mark.parametrize("how", _ways()[1:])  # (a link in an entry fails its manifest)
def test_a_planted_unpacked_fmu_is_unpacked_anew_never_loaded(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, native_dir: Path, how: str) -> None:
    # (a reviewer) An unpacked FMU's entry carries its own manifest: whoever could write
    # the entry could rewrite both, and its binary, another user's and writable by all,
    # was loaded. The entry must be the user's own, as every cache folder.
    from crashfmu.fmu import content_cache
    from crashfmu.fmu.cache_trust import own_file

    monkeypatch.setenv("CRASHFMU_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(content_cache, "_READ", {})  # (this process's memo: a new run)
    fmu = content_cache.read_fmu(native_dir / "Belt.fmu")
    assert fmu.folder is not None
    binary = fmu.folder / fmu.binary
    built = binary.read_bytes()
    if how == "writable by others":
        binary.chmod(0o666)
    else:
        os.chown(binary, NOBODY, NOBODY)
    assert not own_file(binary)
    monkeypatch.setattr(content_cache, "_READ", {})
    again = content_cache.read_fmu(native_dir / "Belt.fmu")
    assert again.folder == fmu.folder
    assert own_file(binary)  # unpacked anew, of the same bytes
    assert binary.read_bytes() == built


@pytest.mark.parametrize("engine", [["--engine", "native"], []])  # (and the default, auto)
@pytest.mark.parametrize("cache", ["relative/cache", "a file"])
def test_a_cache_variable_that_names_no_absolute_folder_is_refused_naming_it(
        tmp_path: Path, native_dir: Path, cache: str, engine: list[str]) -> None:
    # CRASHFMU_CACHE=relative/cache ran the compiler into the working folder and then was
    # a ValueError's traceback from the run loop (a relative path has no file URI for the
    # FMUs' resources); a file there was "<file>/runloop/fmus Not a directory".
    import subprocess
    import sys

    given = cache
    if cache == "a file":
        given = str(tmp_path / "cache.txt")
        Path(given).write_text("not a folder\n")
    work = tmp_path / "work"
    work.mkdir()
    env = {**os.environ, "CRASHFMU_CACHE": given}
    done = subprocess.run([sys.executable, "-m", "crashfmu.cli", "system",
                           str(native_dir / "BeltedOccupantOneWay.ssp"), *engine,
                           "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, check=False, cwd=work, env=env)
    why = "not an absolute path" if cache == "relative/cache" else "which is not a folder"
    assert done.stderr.splitlines() == [
        f"crashfmu system: $CRASHFMU_CACHE is {given!r}, {why}; set it to "
        + ("the absolute path of a folder of your own (or unset it for ~/.cache/crashfmu)"
           if cache == "relative/cache" else
           "a folder of your own (one that does not exist is made), or unset it for "
           "~/.cache/crashfmu")]
    assert done.returncode == 1  # a BuildError, as a cache folder others may write
    assert list(work.iterdir()) == []  # nothing compiled into the working folder
    if cache == "a file":
        assert Path(given).read_text() == "not a folder\n"


def _crashfmu(*argv: str, cwd: Path, **env: str | None) -> subprocess.CompletedProcess[str]:
    """The real CLI in a subprocess, in ``cwd``, with ``env`` set over this environment
    (None: unset), matplotlib's own cache kept out of ``cwd``."""
    full = {k: v for k, v in os.environ.items() if k != "CRASHFMU_CACHE"}
    full["MPLCONFIGDIR"] = str(cwd.parent / "mpl")
    for name, value in env.items():
        if value is None:
            full.pop(name, None)
        else:
            full[name] = value
    return subprocess.run([sys.executable, "-m", "crashfmu.cli", *argv], capture_output=True,
                          text=True, check=False, cwd=cwd, env=full)


def _commands(native_dir: Path, out: Path) -> dict[str, list[str]]:
    """A system and CrashPulse alone, each on the default engine (auto)."""
    return {"system": ["system", str(native_dir / "BeltedOccupantOneWay.ssp"), "--out",
                       str(out / "system")],
            "compare": ["compare", "--fmu", str(native_dir / "CrashPulse.fmu"),
                        "--stop-time", "0.1", "--out", str(out / "compare")]}


@pytest.mark.parametrize("command", ["system", "compare"])
def test_a_relative_xdg_cache_home_is_ignored_for_the_home_folders_cache(
        tmp_path: Path, native_dir: Path, command: str) -> None:
    # XDG_CACHE_HOME=rel gave the cache rel/crashfmu: the run loop compiled into the
    # working folder, then a ValueError's traceback (no file URI for a relative path). The
    # XDG spec says a relative one is to be ignored: ~/.cache, as the downloads' cache did.
    work = tmp_path / "work"
    work.mkdir()
    home = tmp_path / "home"
    done = _crashfmu(*_commands(native_dir, tmp_path / "out")[command], cwd=work,
                     XDG_CACHE_HOME="rel", HOME=str(home))
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    assert list(work.iterdir()) == []  # nothing compiled into the working folder
    assert (home / ".cache" / "crashfmu" / "runloop" / "fmus").is_dir()  # it ran in C


@pytest.mark.parametrize("command", ["system", "compare"])
@pytest.mark.parametrize("home", ["", "relative/home"])
def test_an_empty_or_relative_home_is_refused_on_the_default_engine(
        tmp_path: Path, native_dir: Path, command: str, home: str) -> None:
    # HOME="" (a service's environment) made the cache the relative .cache/crashfmu, of the
    # working folder: refused in one line naming the variable to set, as fetch refuses it.
    work = tmp_path / "work"
    work.mkdir()
    done = _crashfmu(*_commands(native_dir, tmp_path / "out")[command], cwd=work,
                     XDG_CACHE_HOME=None, HOME=home)
    shown = "empty" if not home else f"{home!r}, not an absolute path"
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"crashfmu {command}: no cache folder for crashfmu: $HOME is "
                               f"{shown}, and the cache would land in ")
    assert lines[0].endswith("; set $CRASHFMU_CACHE to the absolute path of a folder of your "
                             "own (or set $HOME)")
    assert done.returncode == 1
    assert list(work.iterdir()) == []


@pytest.mark.parametrize("cache", ["relative/cache", "a file"])
def test_a_bad_cache_variable_is_no_reason_to_fall_back_but_a_refusal(
        tmp_path: Path, cache: str) -> None:
    # runloop_problem() turned the cache's BuildError into a reason the run loop could not
    # be used, so the default engine ran on fmpy with a note, and the process kept it as
    # the run loop's problem: fixed, the variable, the run loop stayed unavailable. Only a
    # missing compiler or platform is such a reason; a bad variable is refused.
    given = cache
    if cache == "a file":
        given = str(tmp_path / "cache.txt")
        Path(given).write_text("not a folder\n")
    script = "\n".join([
        "import os",
        "from crashfmu.errors import BuildError",
        "from crashfmu.fmu.compiler_cache import runloop_problem",
        "try:",
        "    print('reason:', runloop_problem())",
        "except BuildError as error:",
        "    print('refused:', error)",
        f"os.environ['CRASHFMU_CACHE'] = {str(tmp_path / 'cache')!r}",
        "print('then:', runloop_problem())",
    ])
    work = tmp_path / "work"
    work.mkdir()
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          check=False, cwd=work, env={**os.environ, "CRASHFMU_CACHE": given})
    assert done.returncode == 0, done.stderr
    first, then = done.stdout.splitlines()
    why = "not an absolute path" if cache == "relative/cache" else "which is not a folder"
    assert first.startswith(f"refused: $CRASHFMU_CACHE is {given!r}, {why}; set it to ")
    assert then == "then: None"  # the run loop, once the variable names a folder
    assert list(work.iterdir()) == []

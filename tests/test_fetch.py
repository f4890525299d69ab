"""crashfmu fetch nhtsa NUMBER and nhtsa:NUMBER, against a local HTTP server.

The server (Python's http.server on 127.0.0.1, started here and stopped by its process id)
serves, at NHTSA's address layout, a zip archive the test makes from the data folder of
test 10146. No test contacts NHTSA: every run gets the base address of a local server, or
of a port on 127.0.0.1 that nothing listens on, and a cache folder of its own.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from nhtsa_10146 import EV5, zip_of_the_folder
from records import write_nhtsa

from crashfmu.pulse.fetch import (
    BASE_URL_VARIABLE,
    CACHE_VARIABLE,
    NHTSA_BASE_URL,
    FetchError,
    archive_url,
    cache_folder,
    fetch_nhtsa_test,
    nhtsa_test_number,
)


def _closed_port() -> int:
    """A port on 127.0.0.1 that nothing listens on (bound, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(autouse=True)
def _nowhere_but_here(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """No test of this file can reach NHTSA: the base address defaults to a closed local
    port, and the cache is a fresh folder."""
    monkeypatch.setenv(BASE_URL_VARIABLE, f"http://127.0.0.1:{_closed_port()}")
    monkeypatch.setenv(CACHE_VARIABLE, str(tmp_path / "cache"))
    monkeypatch.setenv("NO_PROXY", "127.0.0.1,localhost")


@dataclass
class Server:
    url: str
    root: Path
    log: Path

    def requests(self) -> list[str]:
        return [line for line in self.log.read_text().splitlines() if '"GET ' in line]


@pytest.fixture
def server(tmp_path: Path) -> Iterator[Server]:
    """http.server on 127.0.0.1 over a folder laid out as NHTSA's database."""
    root = tmp_path / "www"
    root.mkdir()
    log = tmp_path / "server.log"
    with log.open("w") as err:
        process = subprocess.Popen(
            [sys.executable, "-u", "-m", "http.server", "0", "--bind", "127.0.0.1",
             "--directory", str(root)], stdout=subprocess.PIPE, stderr=err, text=True)
    try:
        assert process.stdout is not None
        first = process.stdout.readline()  # "Serving HTTP on 127.0.0.1 port N (...) ..."
        port = int(first.split(" port ")[1].split()[0])
        yield Server(f"http://127.0.0.1:{port}", root, log)
    finally:
        process.terminate()
        process.wait(timeout=10)
        if process.stdout is not None:
            process.stdout.close()


def _serve_10146(server: Server) -> Path:
    place = server.root / "v10000" / "v10100"
    place.mkdir(parents=True)
    return zip_of_the_folder(place / "v10146.zip")


def _cli(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "crashfmu.cli", *args], capture_output=True,
                          text=True, check=False, env={**os.environ, **(env or {})})


def test_the_address_follows_nhtsa_s_layout() -> None:
    """Folders by ten thousands and by hundreds, five-digit names: 10146 as the data
    folder's README gives it, 7504 as NHTSA serves it (v00000/v07500/v07504.zip)."""
    assert archive_url(10146) == f"{NHTSA_BASE_URL}/v10000/v10100/v10146.zip"
    assert archive_url(10146) == ("https://nrd-static.nhtsa.dot.gov/compress/ev/vehdb/"
                                  "v10000/v10100/v10146.zip")
    assert archive_url(7504, "http://mirror/") == "http://mirror/v00000/v07500/v07504.zip"
    assert archive_url(123456, "http://m") == "http://m/v120000/v123400/v123456.zip"
    assert nhtsa_test_number(" 10146 ") == 10146
    # A superscript two is a digit to str.isdigit and none to int (a traceback); an
    # Arabic-Indic or a full-width digit is one to int as well: none is a test number.
    for bad in ("abc", "0", "-5", "10146.0", "1e4", "1000000", "\u00b2", "\u0661\u0662",
                "\uff11\uff12"):
        with pytest.raises(FetchError, match="a whole number from 1 to 999999"):
            nhtsa_test_number(bad)


@pytest.mark.needs_nhtsa
def test_fetch_downloads_once_and_keeps_it(server: Server, tmp_path: Path) -> None:
    served = _serve_10146(server)
    env = {BASE_URL_VARIABLE: server.url}
    done = _cli("fetch", "nhtsa", "10146", "--to", str(tmp_path / "mine"), env=env)
    assert done.returncode == 0, done.stderr
    cached = tmp_path / "cache" / "nhtsa" / "v10146.zip"
    assert cached.read_bytes() == served.read_bytes()
    assert (tmp_path / "mine" / "v10146.zip").read_bytes() == served.read_bytes()
    assert f"downloaded from {server.url}/v10000/v10100/v10146.zip" in done.stdout
    assert ("NCAP - 2018 TOYOTA CAMRY LE 4-DOOR SEDAN; 634 channels; vehicle 1: 57.09 km/h, "
            "1719 kg, static crush 455.7 mm") in done.stdout
    assert server.requests() == [server.requests()[0]]
    assert "GET /v10000/v10100/v10146.zip HTTP/1.1\" 200" in server.requests()[0]
    again = _cli("fetch", "nhtsa", "10146", env=env)
    assert again.returncode == 0, again.stderr
    assert "in the cache already" in again.stdout
    assert len(server.requests()) == 1  # not downloaded twice


@pytest.mark.needs_nhtsa
def test_nhtsa_number_reads_as_the_folder_does(server: Server, tmp_path: Path) -> None:
    """``nhtsa:10146`` wherever a pulse file is asked for: downloaded on first use, read
    from the cache after, even with no server; the numbers those of the data folder."""
    _serve_10146(server)
    env = {BASE_URL_VARIABLE: server.url}
    args = ["metrics", "--channel", "93", "--cfc", "60", "--json"]
    by_number = _cli(*args[:1], "nhtsa:10146", *args[1:], env=env)
    assert by_number.returncode == 0, by_number.stderr
    by_folder = _cli(*args[:1], str(EV5), *args[1:])
    ours, folder = json.loads(by_number.stdout), json.loads(by_folder.stdout)
    assert ours["metrics"] == folder["metrics"]
    assert ours["static_crush"] == folder["static_crush"]
    assert ours["source"] == f"{tmp_path / 'cache' / 'nhtsa' / 'v10146.zip'}:v10146.093"
    # The server gone, the cache serves; invert --pulse takes the number too.
    inverted = _cli("invert", "--pulse", "nhtsa:10146", "--channel", "93", "--cfc", "60",
                    "--json", env={BASE_URL_VARIABLE: f"http://127.0.0.1:{_closed_port()}"})
    assert inverted.returncode == 0, inverted.stderr
    assert json.loads(inverted.stdout)["mass"]["value"] == 1719.0
    assert len(server.requests()) == 1


def test_no_network_is_one_line_and_exit_2(tmp_path: Path) -> None:
    port = _closed_port()
    for argv in (["fetch", "nhtsa", "10146"], ["metrics", "nhtsa:10146"]):
        done = _cli(*argv, env={BASE_URL_VARIABLE: f"http://127.0.0.1:{port}"})
        assert done.returncode == 2
        assert done.stderr.splitlines() == [
            f"crashfmu {argv[0]}: NHTSA test 10146: cannot connect to 127.0.0.1:{port} (no "
            f"network, or the server is down?); the address is ${BASE_URL_VARIABLE}"]
    done = _cli("fetch", "nhtsa", "10146", "--base-url", f"http://127.0.0.1:{port}")
    assert done.stderr.endswith("the address is --base-url\n")
    assert not (tmp_path / "cache" / "nhtsa" / "v10146.zip").exists()


@pytest.mark.needs_nhtsa
def test_a_test_that_does_not_exist_is_one_line_and_exit_2(server: Server,
                                                           tmp_path: Path) -> None:
    _serve_10146(server)
    done = _cli("fetch", "nhtsa", "10147", env={BASE_URL_VARIABLE: server.url})
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        f"crashfmu fetch: NHTSA test 10147: there is no such test at {server.url}/v10000/"
        f"v10100/v10147.zip (HTTP 404): check the number in NHTSA's Vehicle Crash Test "
        f"Database"]
    assert not list((tmp_path / "cache" / "nhtsa").glob("*"))  # no partial file is kept


def test_an_answer_that_is_no_test_archive_is_not_kept(server: Server,
                                                       tmp_path: Path) -> None:
    """A server may answer 200 with an error page: refused, and not left in the cache."""
    place = server.root / "v10000" / "v10100"
    place.mkdir(parents=True)
    (place / "v10148.zip").write_text("<html>maintenance</html>\n")
    with pytest.raises(FetchError, match=r"NHTSA test 10148: .*/v10148\.zip answered with "
                                         r"not a zip archive \(25 bytes\), not the test's "
                                         r"archive; nothing was kept"):
        fetch_nhtsa_test(10148, base_url=server.url, progress=False)
    assert not (tmp_path / "cache" / "nhtsa" / "v10148.zip").exists()


@pytest.mark.parametrize(("argv", "message"), [
    (["fetch", "nhtsa", "abc"], "NHTSA test 'abc': a test is named by its number"),
    (["fetch", "nhtsa", "0"], "NHTSA test '0': a test is named by its number"),
    (["metrics", "nhtsa:ten"], "NHTSA test 'ten': a test is named by its number"),
    (["fetch", "iihs", "10146"], "argument database: invalid choice: 'iihs'"),
    (["fetch", "nhtsa", "10146", "--base-url", "ftp://example.org/ev"],
     "base address 'ftp://example.org/ev' (--base-url): give an http:// or https://"),
])
def test_bad_requests_are_one_line_and_exit_2(argv: list[str], message: str) -> None:
    done = _cli(*argv)
    assert done.returncode == 2
    assert len(done.stderr.splitlines()) == 1
    assert message in done.stderr


@pytest.mark.parametrize("home", ["", "relative/home"])
def test_an_empty_or_relative_home_is_refused_not_a_cache_in_root(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path, home: str) -> None:
    """``HOME=""`` made the cache ``/.cache/crashfmu``: refused in one line, naming the
    variable that sets the cache; nothing is written anywhere (the working folder here)."""
    monkeypatch.delenv(CACHE_VARIABLE)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setenv("HOME", home)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(FetchError, match=rf"no cache folder for crashfmu: \$HOME is "
                                         rf".*; set \${CACHE_VARIABLE} to the absolute path"):
        cache_folder()
    env = {k: v for k, v in os.environ.items() if k != CACHE_VARIABLE}
    done = subprocess.run([sys.executable, "-m", "crashfmu.cli", "fetch", "nhtsa", "10146"],
                          capture_output=True, text=True, check=False, env=env)
    assert done.returncode == 2
    assert len(done.stderr.splitlines()) == 1
    assert f"set ${CACHE_VARIABLE}" in done.stderr
    assert list(tmp_path.iterdir()) == []
    # An absolute XDG_CACHE_HOME says where, whatever HOME is.
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_folder() == tmp_path / "xdg" / "crashfmu" / "nhtsa"


def test_a_relative_cache_variable_is_refused_naming_it(monkeypatch: pytest.MonkeyPatch,
                                                       tmp_path: Path) -> None:
    """A relative ``$CRASHFMU_CACHE`` put each download below the working folder of the
    moment, where a run from another folder did not find it: refused as the FMU cache
    refuses it."""
    monkeypatch.setenv(CACHE_VARIABLE, "relative/cache")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(FetchError) as refused:
        cache_folder()
    assert str(refused.value) == (
        f"${CACHE_VARIABLE} is 'relative/cache', not an absolute path; set it to the "
        f"absolute path of a folder of your own (or unset it for ~/.cache/crashfmu)")
    assert list(tmp_path.iterdir()) == []


def test_a_cache_variable_that_names_a_file_is_refused_naming_it(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """``$CRASHFMU_CACHE`` naming a file was taken (``<file>/nhtsa``), and the download then
    failed with "Not a directory" of a folder below it: refused as the run loop's and the
    native builds' cache refuse it, the same words, the file left as it is."""
    given = tmp_path / "cache.txt"
    given.write_text("not a folder\n")
    monkeypatch.setenv(CACHE_VARIABLE, str(given))
    with pytest.raises(FetchError) as refused:
        cache_folder()
    assert str(refused.value) == (
        f"${CACHE_VARIABLE} is {str(given)!r}, which is not a folder; set it to a folder of "
        f"your own (one that does not exist is made), or unset it for ~/.cache/crashfmu")
    done = subprocess.run([sys.executable, "-m", "crashfmu.cli", "fetch", "nhtsa", "10146"],
                          capture_output=True, text=True, check=False, cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.splitlines() == [f"crashfmu fetch: {refused.value}"]
    assert given.read_text() == "not a folder\n"


@pytest.mark.parametrize("xdg", ["absolute", "relative", "unset"])
def test_the_downloads_are_in_the_cache_folder_of_the_run_loop_and_the_builds(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path, xdg: str) -> None:
    """One cache folder, read from the variables one way: the downloads' ``nhtsa/`` beside
    the run loop's ``runloop/`` and the native builds' ``binaries/``. A relative
    ``$XDG_CACHE_HOME`` is ignored (the XDG spec), for ~/.cache: the run loop's cache took
    it as it was, below the working folder, while the downloads' did not."""
    from crashfmu.fmu.compiler_cache import cache_folder as runloop_folder
    from crashfmu.fmu.native_compile import binary_cache

    monkeypatch.delenv(CACHE_VARIABLE)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    if xdg == "absolute":
        monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    elif xdg == "relative":
        monkeypatch.setenv("XDG_CACHE_HOME", "relative/xdg")
    else:
        monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.chdir(tmp_path)
    root = tmp_path / ("xdg" if xdg == "absolute" else "home/.cache") / "crashfmu"
    assert cache_folder() == root / "nhtsa"
    assert runloop_folder() == root / "runloop"
    assert binary_cache() == root / "binaries"


# -- Only a usable archive is kept -----------------------------------------------------------

def _serve_synthetic(server: Server, tmp_path: Path, *, members: str = "all",
                     corrupt: bool = False) -> Path:
    """NHTSA's address of test 99999 on the local server: a zip of the synthetic NHTSA test
    (``records.write_nhtsa``), whole, with its EV5 file only, or with one byte of a channel
    file flipped (stored uncompressed, so that the byte is a sample's and only the CRC can
    tell)."""
    test = write_nhtsa(tmp_path / "synthetic")
    place = server.root / "v90000" / "v99900"
    place.mkdir(parents=True, exist_ok=True)
    archive = place / "v99999.zip"
    files = sorted(test.iterdir()) if members == "all" else [test / "v99999.EV5"]
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_STORED) as z:
        for file in files:
            z.write(file, file.name)
    if corrupt:
        data = bytearray(archive.read_bytes())
        sample = (test / "v99999.093").read_bytes()[:2000]
        at = data.index(sample) + 1000
        data[at] = ord("7") if data[at] != ord("7") else ord("3")
        archive.write_bytes(bytes(data))
    return archive


def _cached(tmp_path: Path) -> list[str]:
    folder = tmp_path / "cache" / "nhtsa"
    return sorted(p.name for p in folder.iterdir()) if folder.exists() else []


@pytest.mark.parametrize(("damage", "message"), [
    ("crc", r"NHTSA test 99999: member 'v99999\.\d{3}' of the archive \(\d+ bytes\) fails its "
            r"CRC check: the download is damaged; nothing was kept"),
    ("no channels", r"NHTSA test 99999: the archive \(\d+ bytes, 1 members\) holds not any "
                    r"channel file \(v99999\.001, \.\.\.\), so no pulse can be read from it"),
])
def test_an_archive_that_cannot_be_used_is_not_cached(server: Server, tmp_path: Path,
                                                      damage: str, message: str) -> None:
    """A member with a bad CRC, or an archive without the channel files, was cached: every
    later run failed, and a refetch said "in the cache already". Refused, nothing kept,
    and the next fetch downloads it again (and keeps it, once whole)."""
    _serve_synthetic(server, tmp_path, members="ev5" if damage == "no channels" else "all",
                     corrupt=damage == "crc")
    with pytest.raises(FetchError, match=message):
        fetch_nhtsa_test(99999, base_url=server.url, progress=False)
    assert _cached(tmp_path) == []
    done = _cli("fetch", "nhtsa", "99999", env={BASE_URL_VARIABLE: server.url})
    assert done.returncode == 2
    assert len(done.stderr.splitlines()) == 1
    assert "nothing was kept" in done.stderr
    assert _cached(tmp_path) == []
    _serve_synthetic(server, tmp_path)  # the server mended: downloaded, checked, kept
    fetched = fetch_nhtsa_test(99999, base_url=server.url, progress=False)
    assert fetched.downloaded
    assert _cached(tmp_path) == ["v99999.zip"]
    assert len(server.requests()) == 3


def test_an_archive_larger_than_the_cap_is_given_up(server: Server, tmp_path: Path) -> None:
    served = _serve_synthetic(server, tmp_path)
    cap = served.stat().st_size // 2
    with pytest.raises(FetchError, match=rf"NHTSA test 99999: .*/v99999\.zip sends more than "
                                         rf"{cap / 1e6:g} MB .* given up, nothing was kept"):
        fetch_nhtsa_test(99999, base_url=server.url, progress=False, max_bytes=cap)
    assert _cached(tmp_path) == []


#: A server that announces 100 kB and sends one byte every 0.2 s (a stalled transfer that
#: never trips a timeout between reads); it prints its port, then serves until stopped.
_SLOW_SERVER = """
import http.server, sys, time
class Slow(http.server.BaseHTTPRequestHandler):
    def do_GET(self):
        self.send_response(200)
        self.send_header("Content-Length", "100000")
        self.end_headers()
        for _ in range(100000):
            self.wfile.write(b"P")
            self.wfile.flush()
            time.sleep(0.2)
    def log_message(self, *args):
        pass
server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Slow)
server.daemon_threads = True
print(server.server_address[1], flush=True)
server.serve_forever()
"""


def test_a_stalled_server_is_given_up_at_the_deadline(tmp_path: Path) -> None:
    """1 byte every 0.2 s: given up at the total deadline (1 s here, a parameter: 600 s
    by default), with nothing left in the cache, not even the temporary file."""
    import time

    process = subprocess.Popen([sys.executable, "-u", "-c", _SLOW_SERVER],
                               stdout=subprocess.PIPE, text=True)
    try:
        assert process.stdout is not None
        port = int(process.stdout.readline())
        started = time.monotonic()
        with pytest.raises(FetchError, match=r"NHTSA test 10146: .*v10146\.zip sent \d+ bytes "
                                             r"in 1 s and the download is not done within "
                                             r"the 1 s allowed; given up, nothing was kept"):
            fetch_nhtsa_test(10146, base_url=f"http://127.0.0.1:{port}", progress=False,
                             deadline=1.0)
        # The deadline, plus one byte's wait and the connection: well under 5 s.
        assert time.monotonic() - started < 5.0
        assert _cached(tmp_path) == []
    finally:
        process.terminate()
        process.wait(timeout=10)
        if process.stdout is not None:
            process.stdout.close()


def _archive_of(test: Path, archive: Path) -> Path:
    archive.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(archive, "w") as z:
        for file in sorted(test.iterdir()):
            z.write(file, file.name)
    return archive


def test_a_cached_archive_of_another_test_is_refused_and_left_alone(tmp_path: Path) -> None:
    """v99998.zip in the cache holding test 99999 was read as test 99998. It is checked
    as a download is, refused saying to delete it, and left where it is."""
    test = write_nhtsa(tmp_path / "synthetic")
    cached = _archive_of(test, tmp_path / "cache" / "nhtsa" / "v99998.zip")
    with pytest.raises(FetchError) as refused:
        fetch_nhtsa_test(99998, progress=False)
    assert str(refused.value) == (
        f"NHTSA test 99998: the cached archive {cached} ({cached.stat().st_size} bytes, "
        f"4 members) holds not the test's v99998.EV5 nor any channel file (v99998.001, "
        f"...), so no pulse can be read from it; it is left as it is: delete {cached}, and "
        f"crashfmu fetch nhtsa 99998 (or nhtsa:99998) downloads the test again")
    assert cached.is_file()
    done = _cli("metrics", "nhtsa:99998")
    assert done.returncode == 2
    assert done.stderr.splitlines() == [f"crashfmu metrics: {refused.value}"]
    good = _archive_of(test, tmp_path / "cache" / "nhtsa" / "v99999.zip")
    assert fetch_nhtsa_test(99999, progress=False).path == good  # a sound one is used


def test_a_cached_archive_that_is_a_link_is_refused(tmp_path: Path) -> None:
    """A link in the cache was followed to whatever it names; even a link to a sound
    archive is refused, as crashfmu never puts one there."""
    test = write_nhtsa(tmp_path / "synthetic")
    elsewhere = _archive_of(test, tmp_path / "elsewhere" / "v99999.zip")
    link = tmp_path / "cache" / "nhtsa" / "v99999.zip"
    link.parent.mkdir(parents=True)
    link.symlink_to(elsewhere)
    with pytest.raises(FetchError) as refused:
        fetch_nhtsa_test(99999, progress=False)
    assert str(refused.value) == (
        f"NHTSA test 99999: the cached archive {link} is a link (to '{elsewhere}'), not an "
        f"archive crashfmu downloaded; it is left as it is: delete the link, and crashfmu "
        f"fetch nhtsa 99999 (or nhtsa:99999) downloads the test again")
    assert link.is_symlink()

"""NHTSA crash tests by their number: downloaded once from NHTSA's Vehicle Crash Test
Database, kept in a cache, and read from there (``crashfmu fetch nhtsa 10146``, or
``nhtsa:10146`` wherever a pulse file is asked for).

NHTSA serves test N as one zip archive, ``vNNNNN.zip`` (five digits, zero-padded), in a
folder by ten thousands and one by hundreds of the number: test 10146 is
``<base>/v10000/v10100/v10146.zip``, test 7504 ``<base>/v00000/v07500/v07504.zip``. The
base address is NHTSA's (``NHTSA_BASE_URL``) unless ``base_url`` or the environment
variable ``CRASHFMU_NHTSA_URL`` names another: a mirror, or a local server in the tests.

The cache is crashfmu's cache folder (``crashfmu.cache.cache_root``, the run loop's and
the native builds' too): the folder ``CRASHFMU_CACHE`` names, else ``crashfmu`` in an
absolute ``$XDG_CACHE_HOME`` or in ``~/.cache``, with the archives in ``nhtsa/``. A
relative or file ``$CRASHFMU_CACHE`` is refused, and so is an empty or relative ``$HOME``
where it would say where, saying to set ``CRASHFMU_CACHE``, rather than a cache in
``/.cache`` or below the working folder. A test is downloaded once; delete
the archive to download it again.

Only an archive crashfmu can use is kept, and one found in the cache is checked again as a
download is (and refused if it is a link, or fails: the message says to delete it). It is
downloaded to a temporary file beside its place in the cache
(``.vNNNNN.zip.<random>.part``), at most ``ARCHIVE_BYTES`` of it and within ``DEADLINE``
seconds in all (a server that sends a byte every few seconds never
trips a timeout between reads), then checked (``check_fetched_archive``: a zip whose
member names and sizes pass ``crashfmu.pulse.zipped.check_test_archive``, every member's CRC
right, the test's EV5 file and at least one channel file of the test in it), and only then
moved into place. Whatever goes wrong, the temporary file is removed: nothing is cached
that a later run would trip over.
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from urllib.parse import urlsplit

from ..cache import CACHE_VARIABLE, cache_root
from ..errors import BuildError, InputError

__all__ = [
    "BASE_URL_VARIABLE",
    "CACHE_VARIABLE",
    "NHTSA_BASE_URL",
    "FetchError",
    "FetchedTest",
    "archive_url",
    "base_url_in_force",
    "cache_folder",
    "check_fetched_archive",
    "fetch_nhtsa_test",
    "nhtsa_test_number",
]

#: Where NHTSA's Vehicle Crash Test Database serves its tests as EV5 archives.
NHTSA_BASE_URL = "https://nrd-static.nhtsa.dot.gov/compress/ev/vehdb"
#: Environment variable for another base address (a mirror, a local server).
BASE_URL_VARIABLE = "CRASHFMU_NHTSA_URL"
#: Seconds to wait for the server to connect or to send anything, before giving up.
TIMEOUT = 60.0
#: Seconds a whole download may take [s]: a test of some hundred MB at 1 MB/s, twice over.
DEADLINE = 600.0
#: The largest archive downloaded [bytes]; NHTSA's archives of full tests are some tens
#: to a few hundred MB.
ARCHIVE_BYTES = 2 * 1024 ** 3
#: The highest test number the address layout (five digits and more) is written for.
LARGEST_TEST = 999_999


class FetchError(InputError):
    """A test that could not be downloaded: the message says why in one line."""


@dataclass(frozen=True)
class FetchedTest:
    """An NHTSA test's archive in the cache."""

    number: int
    path: Path        #: the archive in the cache
    url: str          #: where it is (or was) downloaded from
    downloaded: bool  #: False: it was in the cache already


def nhtsa_test_number(text: str | int) -> int:
    """The test number in ``text`` ("10146"), or a FetchError saying what is allowed."""
    value = str(text).strip()
    if not (value.isascii() and value.isdigit()) or not 1 <= int(value) <= LARGEST_TEST:
        raise FetchError(f"NHTSA test {value!r}: a test is named by its number in NHTSA's "
                         f"Vehicle Crash Test Database, a whole number from 1 to "
                         f"{LARGEST_TEST}, e.g. 10146 (nhtsa:10146)")
    return int(value)


def archive_url(number: int, base_url: str = NHTSA_BASE_URL) -> str:
    """The address of test ``number``'s archive under ``base_url``."""
    return (f"{base_url.rstrip('/')}/v{number // 10000 * 10000:05d}/"
            f"v{number // 100 * 100:05d}/v{number:05d}.zip")


def base_url_in_force(base_url: str | None = None) -> tuple[str, str]:
    """The base address to download from, and what set it (for messages)."""
    if base_url:
        return base_url, "--base-url"
    if os.environ.get(BASE_URL_VARIABLE):
        return os.environ[BASE_URL_VARIABLE], f"${BASE_URL_VARIABLE}"
    return NHTSA_BASE_URL, f"NHTSA's (set ${BASE_URL_VARIABLE} or --base-url for another)"


def cache_folder() -> Path:
    """The folder the archives are kept in: ``nhtsa/`` in crashfmu's cache folder
    (``crashfmu.cache.cache_root``, the same as the run loop's and the native builds'),
    its refusals (a relative ``$CRASHFMU_CACHE`` or one that names a file, an empty or
    relative ``$HOME`` where the home folder would say where) a FetchError in one line.
    """
    try:
        return cache_root() / "nhtsa"
    except BuildError as error:
        raise FetchError(str(error)) from None


def check_fetched_archive(path: Path, number: int, url: str = "", *,
                          cached: bool = False) -> None:
    """Refuse a file that is not a usable archive of NHTSA test ``number``: not a zip (a
    server can answer 200 with an error page), members that may not be unpacked
    (``zipped.check_test_archive``), a member whose CRC does not match, or no EV5 file or no
    channel file of the test. Raises FetchError saying which (and that ``url`` sent it);
    the caller removes the file. With ``cached``, ``path`` is the archive in the cache,
    which is left where it is: the message names it and says how to download it again.
    """
    from .record import PulseFileError
    from .zipped import check_test_archive

    size = path.stat().st_size
    ev5 = f"v{number:05d}.EV5"
    kept = (f"it is left as it is: delete {path}, and crashfmu fetch nhtsa {number} (or "
            f"nhtsa:{number}) downloads the test again" if cached else "nothing was kept")
    what_it = f"the cached archive {path}" if cached else "the archive"
    channel = re.compile(rf"v{number:05d}\.\d{{3}}", re.IGNORECASE)
    try:
        with zipfile.ZipFile(path) as archive:
            try:
                check_test_archive(archive, "the archive")
            except PulseFileError as refused:
                raise FetchError(f"NHTSA test {number}: {what_it} ({size} bytes) may not be "
                                 f"unpacked: {refused}; {kept}") from None
            bad = archive.testzip()  # reads every member, checking its CRC
            names = [PurePosixPath(n).name for n in archive.namelist()]
    except zipfile.BadZipFile as error:
        what = "not a zip archive" if "not a zip file" in str(error) else \
            f"a damaged zip archive ({error})"
        sent = f"{what_it} is" if cached else f"{url or path.name} answered with"
        raise FetchError(f"NHTSA test {number}: {sent} {what} ({size} bytes), not the "
                         f"test's archive; {kept}") from None
    if bad is not None:
        raise FetchError(f"NHTSA test {number}: member {bad[:60]!r} of {what_it} ({size} "
                         f"bytes) fails its CRC check: the download is damaged; "
                         + (kept if cached else
                            "nothing was kept, so the next try downloads it again"))
    missing = []
    if ev5.upper() not in (n.upper() for n in names):
        missing.append(f"the test's {ev5}")
    if not any(channel.fullmatch(n) for n in names):
        missing.append(f"any channel file (v{number:05d}.001, ...)")
    if missing:
        raise FetchError(f"NHTSA test {number}: {what_it} ({size} bytes, {len(names)} "
                         f"members) holds not {' nor '.join(missing)}, so no pulse can be "
                         f"read from it; {kept}")


def _download_error(error: Exception, number: int, url: str, source: str) -> FetchError:
    """One line for what went wrong on the way, from requests' layered exceptions."""
    import requests

    if isinstance(error, requests.HTTPError) and error.response is not None:
        status = error.response.status_code
        if status == 404:
            return FetchError(f"NHTSA test {number}: there is no such test at {url} (HTTP "
                              f"404): check the number in NHTSA's Vehicle Crash Test "
                              f"Database")
        return FetchError(f"NHTSA test {number}: {url} answered HTTP {status} "
                          f"{error.response.reason}; try again later")
    host = urlsplit(url).netloc or url
    if isinstance(error, requests.Timeout):
        why = f"no answer from {host} within {TIMEOUT:g} s"
    elif isinstance(error, requests.ConnectionError):
        why = f"cannot connect to {host}"
    else:
        why = f"{type(error).__name__}: {str(error).splitlines()[0][:120]}"
    return FetchError(f"NHTSA test {number}: {why} (no network, or the server is down?); "
                      f"the address is {source}")


def _download(url: str, part: Path, *, deadline: float, max_bytes: int,
              progress: bool) -> None:
    """Stream ``url`` into ``part``, refusing more than ``max_bytes`` and a download that
    takes longer than ``deadline`` [s] in all. Each read returns what one receive brought
    (``read1``), so the deadline is looked at after every packet, however slow."""
    import requests

    started = time.monotonic()
    with requests.get(url, stream=True, timeout=(TIMEOUT, TIMEOUT)) as response:
        response.raise_for_status()
        stated = response.headers.get("Content-Length", "")
        if stated.isascii() and stated.isdigit() and int(stated) > max_bytes:
            raise _TooLargeError(int(stated))
        received = 0
        shown_at = 0.0
        with part.open("wb") as sink:
            while True:
                chunk = response.raw.read1(1024 ** 2, decode_content=True)
                if not chunk:
                    break
                received += len(chunk)
                if received > max_bytes:
                    raise _TooLargeError(received)
                sink.write(chunk)
                elapsed = time.monotonic() - started
                if elapsed > deadline:
                    raise _TooSlowError(received, elapsed)
                if progress and elapsed - shown_at >= 0.5:
                    shown_at = elapsed
                    sys.stderr.write(f"\r  {received / 1e6:.1f} MB in {elapsed:.0f} s")
        if progress:
            sys.stderr.write("\n")


class _TooLargeError(Exception):
    def __init__(self, size: int) -> None:
        self.size = size


class _TooSlowError(Exception):
    def __init__(self, received: int, elapsed: float) -> None:
        self.received, self.elapsed = received, elapsed


def fetch_nhtsa_test(number: int, *, base_url: str | None = None,
                     progress: bool | None = None, deadline: float = DEADLINE,
                     max_bytes: int = ARCHIVE_BYTES) -> FetchedTest:
    """NHTSA test ``number``'s archive, from the cache, or downloaded into it first.

    ``base_url`` overrides the base address (see the module's notes); ``progress`` shows
    the bytes received on stderr (default: when stderr is a terminal). A download that
    takes more than ``deadline`` [s] in all, or is larger than ``max_bytes`` [bytes], is
    given up. Raises FetchError with a one-line message when the test cannot be had; then
    nothing is left in the cache.
    """
    import requests

    base, source = base_url_in_force(base_url)
    url = archive_url(number, base)
    folder = cache_folder()
    path = folder / f"v{number:05d}.zip"
    if path.is_symlink():
        raise FetchError(f"NHTSA test {number}: the cached archive {path} is a link (to "
                         f"{os.readlink(path)!r}), not an archive crashfmu downloaded; it is "
                         f"left as it is: delete the link, and crashfmu fetch nhtsa {number} "
                         f"(or nhtsa:{number}) downloads the test again")
    if path.is_file():
        # Checked as a download is: a file put there by hand, or another test's, or one
        # damaged since, would otherwise be read as this test.
        try:
            check_fetched_archive(path, number, url, cached=True)
        except OSError as error:
            raise FetchError(f"NHTSA test {number}: the cached archive {path} cannot be "
                             f"read ({error.strerror or error})") from None
        return FetchedTest(number, path, url, downloaded=False)
    if urlsplit(base).scheme not in ("http", "https"):
        raise FetchError(f"base address {base!r} ({source}): give an http:// or https:// "
                         f"address")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        handle, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=folder)
        os.close(handle)
    except OSError as error:
        raise FetchError(f"cache folder {folder}: cannot be written to ({error.strerror}); "
                         f"set ${CACHE_VARIABLE} to a folder you can write to") from None
    part = Path(name)
    try:
        shown = sys.stderr.isatty() if progress is None else progress
        _download(url, part, deadline=deadline, max_bytes=max_bytes, progress=shown)
        check_fetched_archive(part, number, url)
        part.replace(path)
    except requests.RequestException as error:
        raise _download_error(error, number, url, source) from None
    except _TooLargeError as error:
        raise FetchError(f"NHTSA test {number}: {url} sends more than {max_bytes / 1e6:g} MB "
                         f"({error.size / 1e6:.1f} MB so far or announced), more than a crash "
                         f"test's archive; given up, nothing was kept") from None
    except _TooSlowError as error:
        raise FetchError(f"NHTSA test {number}: {url} sent {error.received} bytes in "
                         f"{error.elapsed:.0f} s and the download is not done within the "
                         f"{deadline:g} s allowed; given up, nothing was kept (a slow or "
                         f"stalled server: try again later)") from None
    except OSError as error:
        raise FetchError(f"NHTSA test {number}: cannot be written to {folder} "
                         f"({error.strerror or error})") from None
    finally:
        part.unlink(missing_ok=True)
    return FetchedTest(number, path, url, downloaded=True)

"""NHTSA crash tests by their number: downloaded once from NHTSA's Vehicle Crash Test
Database, kept in a cache, and read from there (``crashfmu fetch nhtsa 10146``, or
``nhtsa:10146`` wherever a pulse file is asked for).

NHTSA serves test N as one zip archive, ``vNNNNN.zip`` (five digits, zero-padded), in a
folder by ten thousands and one by hundreds of the number: test 10146 is
``<base>/v10000/v10100/v10146.zip``, test 7504 ``<base>/v00000/v07500/v07504.zip``. The
base address is NHTSA's (``NHTSA_BASE_URL``) unless ``base_url`` or the environment
variable ``CRASHFMU_NHTSA_URL`` names another: a mirror, or a local server in the tests.

The cache is the folder ``CRASHFMU_CACHE`` names, else the platform's cache folder for
crashfmu (``~/.cache/crashfmu`` on Linux, or ``$XDG_CACHE_HOME/crashfmu``), with the
archives in ``nhtsa/``. An empty or relative ``$HOME`` is refused there, saying to set
``CRASHFMU_CACHE``, rather than a cache in ``/.cache``. A test is
downloaded once (pooch writes it to a temporary file and moves it in place when it is
whole); delete the archive to download it again.
"""

from __future__ import annotations

import logging
import os
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from ..errors import InputError

__all__ = [
    "BASE_URL_VARIABLE",
    "CACHE_VARIABLE",
    "NHTSA_BASE_URL",
    "FetchError",
    "FetchedTest",
    "archive_url",
    "base_url_in_force",
    "cache_folder",
    "fetch_nhtsa_test",
    "nhtsa_test_number",
]

#: Where NHTSA's Vehicle Crash Test Database serves its tests as EV5 archives.
NHTSA_BASE_URL = "https://nrd-static.nhtsa.dot.gov/compress/ev/vehdb"
#: Environment variable for another base address (a mirror, a local server).
BASE_URL_VARIABLE = "CRASHFMU_NHTSA_URL"
#: Environment variable for another cache folder.
CACHE_VARIABLE = "CRASHFMU_CACHE"
#: Seconds to wait for the server before giving up on a download.
TIMEOUT = 60.0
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
    if not value.isdigit() or not 1 <= int(value) <= LARGEST_TEST:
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
    """The folder the archives are kept in (see the module's notes).

    Outside Windows the platform's cache folder is under the home folder, so ``$HOME``
    must be an absolute path (unless ``$CRASHFMU_CACHE``, or on Linux an absolute
    ``$XDG_CACHE_HOME``, says where). An empty or relative ``$HOME`` (``HOME=""`` in a
    service's environment) would put the cache in ``/.cache`` or below the working folder:
    it is refused, naming the variable to set, rather than guessed.
    """
    if os.environ.get(CACHE_VARIABLE):
        return Path(os.environ[CACHE_VARIABLE]) / "nhtsa"
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    home = os.environ.get("HOME")
    given_by_xdg = sys.platform.startswith("linux") and os.path.isabs(xdg)
    if os.name != "nt" and not given_by_xdg and home is not None and not os.path.isabs(home):
        shown = "empty" if not home else f"{home!r}, not an absolute path"
        raise FetchError(f"no cache folder for downloaded tests: $HOME is {shown}, and the "
                         f"cache would land in {os.path.expanduser('~/.cache') or '.cache'}; "
                         f"set ${CACHE_VARIABLE} to a folder to keep them in (or set $HOME)")
    import pooch

    return Path(pooch.os_cache("crashfmu")) / "nhtsa"


def _check_archive(path: Path, number: int, url: str) -> None:
    """Refuse, and remove from the cache, a file that is not the test's archive (a server
    can answer 200 with an error page)."""
    name = f"v{number:05d}.EV5"
    try:
        with zipfile.ZipFile(path) as archive:
            names = [Path(n).name.upper() for n in archive.namelist()]
    except zipfile.BadZipFile:
        names = None
    if names is None or name.upper() not in names:
        size = path.stat().st_size
        path.unlink()
        what = "not a zip archive" if names is None else f"a zip without {name}"
        raise FetchError(f"NHTSA test {number}: {url} answered with {what} ({size} bytes), "
                         f"not the test's archive; nothing was kept")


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


def fetch_nhtsa_test(number: int, *, base_url: str | None = None,
                     progress: bool | None = None) -> FetchedTest:
    """NHTSA test ``number``'s archive, from the cache, or downloaded into it first.

    ``base_url`` overrides the base address (see the module's notes); ``progress`` shows
    a progress bar on stderr (default: when stderr is a terminal). Raises FetchError with
    a one-line message when the test cannot be had.
    """
    import pooch
    import requests

    base, source = base_url_in_force(base_url)
    url = archive_url(number, base)
    folder = cache_folder()
    path = folder / f"v{number:05d}.zip"
    if path.is_file():
        return FetchedTest(number, path, url, downloaded=False)
    if urlsplit(base).scheme not in ("http", "https"):
        raise FetchError(f"base address {base!r} ({source}): give an http:// or https:// "
                         f"address")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise FetchError(f"cache folder {folder}: cannot be created ({error.strerror}); set "
                         f"${CACHE_VARIABLE} to a folder you can write to") from None
    logger = pooch.get_logger()
    level = logger.level
    logger.setLevel(logging.WARNING)  # its "Downloading ..." line; the caller says what
    try:
        shown = sys.stderr.isatty() if progress is None else progress
        downloader = pooch.HTTPDownloader(progressbar=shown, timeout=TIMEOUT)
        pooch.retrieve(url, known_hash=None, fname=path.name, path=folder,
                       downloader=downloader)
    except requests.RequestException as error:
        raise _download_error(error, number, url, source) from None
    except OSError as error:
        raise FetchError(f"NHTSA test {number}: cannot be written to {folder} "
                         f"({error.strerror or error})") from None
    finally:
        logger.setLevel(level)
    _check_archive(path, number, url)
    return FetchedTest(number, path, url, downloaded=True)

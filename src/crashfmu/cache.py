"""Where crashfmu keeps its caches: one folder, ``cache_root``, read from the environment
one way for all of them (the compiled C run loop and the unpacked FMUs, ``runloop/``; the
native builds' objects and binaries, ``binaries/``; the downloaded NHTSA tests,
``nhtsa/``). What may be taken from it is ``crashfmu.fmu.cache_trust``'s concern.
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import BuildError

__all__ = ["CACHE_VARIABLE", "cache_root"]

#: The environment variable that names crashfmu's cache folder.
CACHE_VARIABLE = "CRASHFMU_CACHE"


def cache_root() -> Path:
    """crashfmu's cache folder, of the run loop, the native builds' binaries and the
    downloaded crash tests alike: the one ``$CRASHFMU_CACHE`` names, else ``crashfmu`` in
    ``$XDG_CACHE_HOME`` when that is an absolute path, else in ``~/.cache``. A relative
    ``$XDG_CACHE_HOME`` is ignored, as the XDG Base Directory spec says.

    BuildError, naming the variable, when ``$CRASHFMU_CACHE`` is no absolute path (a
    relative one is another folder from each working folder, and the run loop's resources
    are handed to the FMUs as a file URI, which a relative path has none of: it was a
    ValueError's traceback) or names something that is not a folder (it was "Not a
    directory" of a folder below it); and, outside Windows, when the home folder is what
    would say where but ``$HOME`` is empty or relative (``HOME=""`` in a service's
    environment: the cache would be ``/.cache`` or below the working folder).
    """
    given = os.environ.get(CACHE_VARIABLE)
    if not given:
        xdg = os.environ.get("XDG_CACHE_HOME", "")
        if os.path.isabs(xdg):
            return Path(xdg) / "crashfmu"
        home = os.environ.get("HOME")
        if os.name != "nt" and home is not None and not os.path.isabs(home):
            shown = "empty" if not home else f"{home!r}, not an absolute path"
            raise BuildError(f"no cache folder for crashfmu: $HOME is {shown}, and the "
                             f"cache would land in "
                             f"{os.path.expanduser('~/.cache') or '.cache'}; set "
                             f"${CACHE_VARIABLE} to the absolute path of a folder of your "
                             f"own (or set $HOME)")
        return Path.home() / ".cache" / "crashfmu"
    folder = Path(given)
    if not folder.is_absolute():
        raise BuildError(f"${CACHE_VARIABLE} is {given!r}, not an absolute path; set it to "
                         f"the absolute path of a folder of your own (or unset it for "
                         f"~/.cache/crashfmu)")
    if folder.exists() and not folder.is_dir():
        raise BuildError(f"${CACHE_VARIABLE} is {given!r}, which is not a folder; set it to "
                         f"a folder of your own (one that does not exist is made), or unset "
                         f"it for ~/.cache/crashfmu")
    return folder

"""What crashfmu takes from its cache folder: compiled code that it loads (the C run loop,
the unpacked FMUs' binaries) or ships (the native builds' objects and binaries). Whoever
can write there can put code into every later run and build, so a cache folder must be the
user's own and writable by nobody else (its group may, where that is the user's own
primary group), and an entry must be a regular file of the user's (not a link, not writable
by others); an entry that is not is compiled or unpacked again
and replaced, never loaded. On Windows, whose folders have no POSIX owner and mode, the
checks are the link and regular-file ones only.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ..errors import BuildError

__all__ = ["own_file", "own_folder"]

def _others_may_write(info: os.stat_result) -> bool:
    """Whether someone other than this user owns, or may write, what ``info`` is of. A
    group may write where it is the user's own primary group: with user private groups
    (a umask of 002, Debian's and Ubuntu's for people) that group is the user alone."""
    if not hasattr(os, "getuid"):  # Windows: no POSIX owner and mode to compare
        return False
    if info.st_uid != os.getuid() or info.st_mode & stat.S_IWOTH:
        return True
    return bool(info.st_mode & stat.S_IWGRP) and info.st_gid != os.getgid()


def own_folder(folder: Path, what: str) -> Path:
    """``folder`` (made if missing), once it is known to be the user's own and writable by
    nobody else; BuildError naming it, its owner and mode, and what to do, otherwise."""
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)  # (made: the user's alone)
    info = folder.stat()  # (a link to a folder is the folder it points to, checked so)
    if _others_may_write(info):
        raise BuildError(
            f"{folder}: crashfmu keeps {what} there and loads compiled code from it, so it "
            f"must be a folder of your own that nobody else may write; it is owned by uid "
            f"{info.st_uid} with mode {stat.filemode(info.st_mode)}. Make it yours "
            f"(chmod go-w), or set CRASHFMU_CACHE to a folder of your own")
    return folder


def own_file(path: Path) -> bool:
    """Whether the cache entry ``path`` may be taken: a regular file, not a link, the
    user's own and writable by nobody else (False also when it is missing)."""
    try:
        info = path.lstat()
    except OSError:
        return False
    return stat.S_ISREG(info.st_mode) and not _others_may_write(info)

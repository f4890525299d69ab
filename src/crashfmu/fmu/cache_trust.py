"""What crashfmu takes from its cache folder: compiled code that it loads (the C run loop,
the unpacked FMUs' binaries) or ships (the native builds' objects and binaries). Whoever
can write there can put code into every later run and build, so a cache folder must be the
user's own (or root's: a cache made in an image) and writable by nobody else (its group
may, where it is the user's private group), and an entry must be a regular file of the
same (not a link); an entry that is not is compiled or unpacked again and replaced, never
loaded. On Windows, whose folders have no POSIX owner and mode, the
checks are the link and regular-file ones only.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ..cache import CACHE_VARIABLE, cache_root
from ..errors import BuildError

__all__ = ["CACHE_VARIABLE", "cache_root", "own_file", "own_folder", "own_tree"]


def _who_else_may_write(info: os.stat_result) -> str | None:
    """Who, other than this user (and root, who may write anything anyway), owns or may
    write what ``info`` is of: None when nobody. A group may write where it is the user's
    private group (its name the user's, no other member: Debian's and Ubuntu's umask 002
    for people), not a shared one such as ``users`` or macOS's ``staff``."""
    if not hasattr(os, "getuid"):  # Windows: no POSIX owner and mode to compare
        return None
    if info.st_uid not in (os.getuid(), 0):
        return f"it is owned by uid {info.st_uid}, not by you (uid {os.getuid()}) or root"
    mode = stat.filemode(info.st_mode)
    if info.st_mode & stat.S_IWOTH:
        return f"anyone may write it (mode {mode})"
    if info.st_mode & stat.S_IWGRP and not _private_group(info.st_gid):
        return f"its group (gid {info.st_gid}) may write it (mode {mode})"
    return None


def _private_group(gid: int) -> bool:
    """Whether group ``gid`` is this user's private group: named after the user, with no
    other member listed."""
    import grp
    import pwd

    try:
        group, user = grp.getgrgid(gid), pwd.getpwuid(os.getuid())
    except KeyError:
        return False
    return group.gr_name == user.pw_name and set(group.gr_mem) <= {user.pw_name}


def own_folder(folder: Path, what: str) -> Path:
    """``folder`` (made if missing), once it is known to be the user's own and writable by
    nobody else; BuildError naming it, its owner and mode, and what to do, otherwise."""
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)  # (made: the user's alone)
    info = folder.stat()  # (a link to a folder is the folder it points to, checked so)
    who = _who_else_may_write(info)
    if who is not None:
        raise BuildError(
            f"{folder}: crashfmu keeps {what} there and loads compiled code from it, so it "
            f"must be a folder that nobody but you (or root) may write; {who}. Set "
            f"CRASHFMU_CACHE to a folder of your own (or make this one yours: chown, "
            f"chmod go-w)")
    return folder


def own_file(path: Path) -> bool:
    """Whether the cache entry ``path`` may be taken: a regular file, not a link, the
    user's own and writable by nobody else (False also when it is missing)."""
    try:
        info = path.lstat()
    except OSError:
        return False
    return stat.S_ISREG(info.st_mode) and _who_else_may_write(info) is None


def own_tree(folder: Path) -> bool:
    """Whether ``folder`` and everything in it may be taken: real folders and regular files
    (no link), each the user's own (or root's) and writable by nobody else."""
    try:
        info = folder.lstat()
        if not stat.S_ISDIR(info.st_mode) or _who_else_may_write(info) is not None:
            return False
        for path in folder.rglob("*"):
            if not (own_file(path) or (not path.is_symlink() and path.is_dir()
                                       and _who_else_may_write(path.lstat()) is None)):
                return False
    except OSError:
        return False
    return True

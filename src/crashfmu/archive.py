"""Zip archives whose bytes depend only on their content: FMUs and SSP systems alike.

Below both the FMU builds and the systems, so that each writes its archives the same way.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

__all__ = ["write_archive"]


def write_archive(members: dict[str, bytes], target: Path) -> Path:
    """Write a zip archive (an FMU or an SSP) whose bytes depend only on its content: fixed
    time stamps, binaries executable; written beside and moved into place."""
    part = target.with_name(target.name + ".part")
    with zipfile.ZipFile(part, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, data in members.items():
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.startswith("binaries/") else 0o644) << 16
            archive.writestr(info, data)
    part.replace(target)
    return target

"""NHTSA test 10146, a real full-frontal crash test, where the tests may read it.

The files stay in ``../shared/data/nhtsa/10146/`` beside the clone (they are not copied into
the project: a user's clone has no ``../shared``); tests that need them carry the
``needs_nhtsa`` marker, and conftest.py skips them, saying why, when the folder is not
there. The expected values below are the data folder's README's, which states them from
NHTSA's file: they are not the output of crashfmu's readers.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "nhtsa" / "10146"
EV5 = DATA / "v10146.EV5"

#: From the data folder's README (its table, "closing speed", "test weight", ...).
SPEED_KMH = 57.09
MASS_KG = 1719.0
PROFILE_MM = (380.0, 466.0, 511.0, 518.0, 489.0, 370.0)
TITLE = "NCAP - 2018 TOYOTA CAMRY LE 4-DOOR SEDAN"
CURVES = ("093", "094")  # the two rear seat crossmember X accelerometers
FIRST_TIME, LAST_TIME, INTERVAL = -0.050, 0.2999, 1e-4  # s: "-50 ms to 299.9 ms", 10 kHz


def zip_of_the_folder(archive: Path, *, inner_folder: str | None = None) -> Path:
    """The data folder as a zip archive, as NHTSA hands a test out: its EV5 file and the
    channel files, at the top (NHTSA's layout) or under ``inner_folder``."""
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as z:
        for name in ["v10146.EV5", *(f"v10146.{c}" for c in CURVES)]:
            z.write(DATA / name, f"{inner_folder}/{name}" if inner_folder else name)
    return archive

"""The ISO-MME reader (``crashfmu.pulse.iso_mme``) on test folders written here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from records import A, write_mme

from crashfmu.pulse.readers import read_pulse


def test_the_channel_listing_reads_only_the_header_of_each_channel(tmp_path: Path) -> None:
    """A channel not asked for whose header is sound but whose body is far over the size
    cap (sparse NUL bytes after the samples): listing the channels reads only its header,
    so the vehicle channel is read as if it were not there."""
    test = write_mme(tmp_path)
    other = test / "Channel" / "TEST01.002"
    with other.open("ab") as out:
        out.truncate(64 * 1024 ** 2 + 1)  # the cap, record.TEXT_BYTES, and one byte
    pulse = read_pulse(test)
    assert pulse.source.endswith("TEST01.001")
    # Tolerance: the file holds the samples to 12 significant digits, in g.
    np.testing.assert_allclose(pulse.acceleration, A, rtol=1e-11, atol=1e-9)

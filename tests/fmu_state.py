"""The header of a serialised FMU state, as fmu_src/core/crashfmu_core.c lays it out
(``StateHeader``, format version 3), for tests that damage states on purpose.

The layout is written out here from the C struct, and ``parse_header`` checks it against
real bytes: the magic, the format's version, the build's identity, the model's size (the
rest of the bytes less the checksum) must all read as they should, or the layout here is
stale.
"""

from __future__ import annotations

import ctypes

#: Bytes of the checksum (64-bit FNV-1a) every serialised state ends in.
CHECKSUM_BYTES = 8


class StateHeader(ctypes.Structure):
    """``StateHeader`` of crashfmu_core.c: native alignment, as the C compiler lays it."""

    _fields_ = [("magic", ctypes.c_char * 8), ("format", ctypes.c_uint32),
                ("state", ctypes.c_int32), ("identity", ctypes.c_char * 48),
                ("model_size", ctypes.c_uint64), ("time", ctypes.c_double),
                ("start", ctypes.c_double)]


HEADER_BYTES = ctypes.sizeof(StateHeader)


def parse_header(data: bytes, identity: str) -> StateHeader:
    """The header of serialised state ``data``, checked to be a valid one of the build
    with ``identity`` (its GUID or instantiation token)."""
    header = StateHeader.from_buffer_copy(data[:HEADER_BYTES])
    assert header.magic == b"crashfmu", header.magic
    assert header.format == 3, header.format
    assert header.identity.decode() == identity, header.identity
    assert header.model_size == len(data) - HEADER_BYTES - CHECKSUM_BYTES, header.model_size
    return header

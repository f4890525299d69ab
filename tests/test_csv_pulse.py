"""The CSV reader (``crashfmu.pulse.csv_pulse``) on files written here."""

from __future__ import annotations

from pathlib import Path

import pytest

from crashfmu.pulse.readers import PulseFileError, read_pulse


def test_a_field_over_the_csv_module_s_limit_is_refused_naming_the_line(
        tmp_path: Path) -> None:
    """131073 characters in one field, one over the csv module's default limit: one line
    naming the file and the line, not the module's own error."""
    path = tmp_path / "f.csv"
    path.write_text("time [ms],acceleration [g],note\n0,-1,ok\n0.1,-1," + "x" * 131073
                    + "\n")
    with pytest.raises(PulseFileError) as refused:
        read_pulse(path)
    assert str(refused.value) == (f"{path} line 3: a field is longer than 131072 "
                                  f"characters, the most the CSV reader takes; a pulse's "
                                  f"fields are numbers and column titles")

"""The numbers a file gives a component, checked before any engine takes them: a Real
binding's text, an Integer's range, an enumeration item's value.

Apart from ``crashfmu.systems.values`` (which needs numpy) because the .ssp's reader and
``--set`` use them, and ``crashfmu --version`` imports nothing heavy.
"""

from __future__ import annotations

import math
import re
from typing import Any

from ..errors import InputError

__all__ = ["FMI_INTEGER_RANGE", "check_fmi_integer", "finite_number", "item_value",
           "xs_double", "xs_int"]

#: The lexical forms of XML Schema's xs:double and xs:int, which SSV values and the
#: .ssd's DefaultExperiment are (whitespace around them collapsed). Python's float() and
#: int() take more: "1_000", digits of other scripts ("١٢"), "infinity"; a file that
#: other tools read as an error must not run here as a number.
_XS_DOUBLE = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?|[+-]?INF|NaN", re.ASCII)
_XS_INT = re.compile(r"[+-]?\d+", re.ASCII)


#: What an FMI 2.0 Integer (and Enumeration) holds: a C int of 32 bits. A number outside
#: it is not set as it stands: ctypes (fmpy, libcosim's binding) keeps its low 32 bits
#: without a word, and C's conversion in the run loop is undefined.
FMI_INTEGER_RANGE = (-(2**31), 2**31 - 1)


def check_fmi_integer(value: float, what: str) -> None:
    """Refuse ``value`` (named ``what``) for an Integer or Enumeration where it is outside
    ``FMI_INTEGER_RANGE``: InputError, one line."""
    low, high = FMI_INTEGER_RANGE
    if not low <= value <= high:
        raise InputError(f"{what} = {value:.0f} is outside an FMI Integer's range "
                         f"[{low}, {high}]; an FMU would take it wrapped, not as given")


def xs_double(text: str) -> float:
    """The number an xs:double's text stands for; InputError (a ValueError) for a text that
    is none."""
    if not _XS_DOUBLE.fullmatch(text.strip(" \t\n\r")):
        raise InputError(f"{text!r} is not a number (an xs:double)")
    return float(text)


def xs_int(text: str) -> int:
    """The whole number an xs:int's text stands for; InputError (a ValueError) for a text
    that is none (its range is ``check_fmi_integer``'s)."""
    if not _XS_INT.fullmatch(text.strip(" \t\n\r")):
        raise InputError(f"{text!r} is not a whole number (an xs:int)")
    try:
        return int(text)
    except ValueError:  # more digits than Python converts (4300), far past any xs:int
        raise InputError(f"{text.strip()[:12]!r}... ({len(text.strip())} digits) is not a "
                         f"whole number an xs:int holds (-2147483648 to 2147483647)"
                         ) from None


def finite_number(text: str) -> float:
    """The number of a Real binding's text (an xs:double): ValueError for one that is not,
    and InputError (a ValueError) for NaN and infinities, which no engine refuses and a
    foreign FMU would take as they are."""
    number = xs_double(text)
    if not math.isfinite(number):
        raise InputError(f"{text!r} is not a finite number")
    return number


def item_value(item: Any, where: str) -> int:
    """The value of an enumeration ``Item`` of a model description (an xs:int): InputError
    naming ``where`` for one that is no whole number or outside ``FMI_INTEGER_RANGE``,
    which no engine could set."""
    try:
        value = xs_int(item.get("value", "0"))
    except ValueError:
        raise InputError(f"{where}: its enumeration item {item.get('name', '')!r} has the "
                         f"value {item.get('value')!r}; it must be a whole number") from None
    check_fmi_integer(value, f"{where}: its enumeration item {item.get('name', '')!r}")
    return value

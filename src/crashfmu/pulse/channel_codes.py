"""ISO/TS 13499 (ISO-MME) channel codes, read field by field.

A channel code has 16 characters, in this order:

=====  ==========================  =========  ===================================
chars  field                       example    meaning of the example
=====  ==========================  =========  ===================================
1      test object                 ``1``      vehicle 1
2      position                    ``0``      not a seat position (the vehicle)
3-6    main location               ``VEHC``   vehicle
7-8    fine location 1             ``CG``     centre of gravity
9-10   fine location 2             ``00``     not given
11-12  fine location 3             ``00``     not given (a dummy type on dummies)
13-14  physical dimension          ``AC``     acceleration
15     direction                   ``X``      longitudinal
16     filter class                ``D``      CFC 60
=====  ==========================  =========  ===================================

so ``10VEHCCG0000ACXD`` is vehicle 1's longitudinal acceleration at its centre of gravity,
filtered at CFC 60. The filter class says what the data already went through, which is why
crashfmu refuses to filter a filtered channel again unless told to (``--refilter``).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import InputError

__all__ = ["DIRECTIONS", "FILTER_CLASSES", "ChannelCode", "ChannelCodeError",
           "parse_channel_code"]

#: Filter class letter -> (CFC it stands for, or None; meaning; whether the data is
#: already filtered below the data acquisition's own anti-aliasing).
FILTER_CLASSES: dict[str, tuple[int | None, str, bool]] = {
    "0": (None, "unfiltered", False),
    "P": (None, "prefiltered above CFC 1000 (the acquisition's anti-aliasing only)", False),
    "A": (1000, "CFC 1000", True),
    "B": (600, "CFC 600", True),
    "C": (180, "CFC 180", True),
    "D": (60, "CFC 60", True),
    # The same four classes under the older ISO 6487:1987 / SAE J211:OCT88 definitions.
    "E": (1000, "CFC 1000 (ISO 6487:1987)", True),
    "F": (600, "CFC 600 (ISO 6487:1987)", True),
    "G": (180, "CFC 180 (ISO 6487:1987)", True),
    "H": (60, "CFC 60 (ISO 6487:1987)", True),
    "L": (20, "CFC 20", True),
    "1": (None, "FIR 100 (NHTSA's filter)", True),
    "2": (None, "combined filters A and B (SAE J1727)", True),
    "3": (None, "combined filters B and C", True),
    "Q": (None, "prefiltered below CFC 60", True),
    "S": (None, "a special filter (see the channel header)", True),
    "V": (None, "data from film or video analysis", True),
    "X": (None, "none (a constant channel)", False),
}

#: Direction character -> (axis, whether the sign follows SAE J211).
DIRECTIONS: dict[str, tuple[str, bool]] = {
    "X": ("longitudinal", True), "Y": ("lateral", True), "Z": ("vertical", True),
    "R": ("resultant", True), "0": ("undefined", True),
    # Digits: the same axes with a sign convention that is not SAE J211's.
    "1": ("longitudinal", False), "2": ("lateral", False), "3": ("vertical", False),
}


class ChannelCodeError(InputError):
    """A channel code that is not a 16-character ISO/TS 13499 code."""


@dataclass(frozen=True)
class ChannelCode:
    """The fields of one 16-character channel code (see the module's table)."""

    code: str
    test_object: str
    position: str
    main_location: str
    fine_location_1: str
    fine_location_2: str
    fine_location_3: str
    dimension: str
    direction: str
    filter_class: str

    @property
    def cfc(self) -> int | None:
        """The CFC the data already carries, or None (unfiltered, or another filter)."""
        return FILTER_CLASSES.get(self.filter_class, (None, "", False))[0]

    @property
    def filter_description(self) -> str:
        known = FILTER_CLASSES.get(self.filter_class)
        if known is None:
            return f"filter class {self.filter_class!r}, which ISO/TS 13499 does not define"
        return known[1]

    @property
    def filtered(self) -> bool | None:
        """True if the class says the data went through a filter; None if unknown."""
        known = FILTER_CLASSES.get(self.filter_class)
        return None if known is None else known[2]

    @property
    def axis(self) -> str:
        return DIRECTIONS.get(self.direction, ("unknown", True))[0]

    @property
    def j211_sign(self) -> bool:
        """Whether the sign follows SAE J211 (X forward for a vehicle)."""
        return DIRECTIONS.get(self.direction, ("", True))[1]

    def is_vehicle_longitudinal_acceleration(self) -> bool:
        """Vehicle 1's (or any vehicle's) acceleration along X, at its CG location."""
        return (self.main_location == "VEHC" and self.dimension == "AC"
                and self.axis == "longitudinal")


def parse_channel_code(code: str) -> ChannelCode:
    """The fields of ``code``; anything but 16 characters is refused with the layout."""
    text = code.strip().upper()
    if len(text) != 16:
        raise ChannelCodeError(
            f"channel code {code!r} has {len(text)} characters; an ISO/TS 13499 code has "
            f"16: test object, position, main location (4), fine locations 1-3 (2 each), "
            f"physical dimension (2), direction, filter class, e.g. 10VEHCCG0000ACXD")
    return ChannelCode(text, text[0], text[1], text[2:6], text[6:8], text[8:10],
                       text[10:12], text[12:14], text[14], text[15])

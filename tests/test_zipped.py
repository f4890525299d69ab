"""Zip archives of crash tests as an attacker writes them: the pulse reader's and the fetched
archive's check (``crashfmu.pulse.zipped``) unpack nothing outside their folder and read
nothing outside the archive.

A real test (the synthetic NHTSA test of ``records.write_nhtsa``) lies outside the
temporary folder, and canary files lie beside it and above it: an archive whose member
names point at them is refused, nothing outside changes, and nothing new appears there.
"""

from __future__ import annotations

import stat
import tempfile
import warnings
import zipfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from records import write_nhtsa

from crashfmu.pulse.fetch import FetchError, check_fetched_archive
from crashfmu.pulse.readers import PulseFileError, read_pulse
from crashfmu.pulse.zipped import check_test_archive


class Place:
    """A folder with a real test in ``outside/``, canaries, and ``tmp/``, the temporary
    folder the reader unpacks into (``tempfile.tempdir`` while a test runs)."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.test = write_nhtsa(root / "outside" / "v99999")
        self.tmp = root / "tmp"
        self.tmp.mkdir()
        for canary in (root / "canary.txt", self.tmp / "canary.txt"):
            canary.write_text("canary: nothing may touch this file\n")

    def name(self, template: str) -> str:
        """A member name, with {EV5} the absolute path of the real test's EV5 file and
        {ROOT} the root (both outside the archive)."""
        return template.replace("{EV5}", str(self.test / "v99999.EV5")).replace(
            "{ROOT}", str(self.root))

    def snapshot(self) -> dict[str, tuple[int, int, bytes]]:
        """Every file and folder under the root: size, modification time and content."""
        return {str(p.relative_to(self.root)): (
            p.lstat().st_size, p.lstat().st_mtime_ns,
            p.read_bytes() if p.is_file() and not p.is_symlink() else b"")
            for p in sorted(self.root.rglob("*"))}


@pytest.fixture(scope="module")
def place(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Place]:
    here = Place(tmp_path_factory.mktemp("hostile"))
    saved = tempfile.tempdir
    tempfile.tempdir = str(here.tmp)
    try:
        yield here
    finally:
        tempfile.tempdir = saved


def _zip(path: Path, members: list[tuple[str, bytes, bool]]) -> Path:
    """A zip of (name, content, is a symbolic link) members, names written as they are."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z, warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # a name twice: one more attack
        for name, content, link in members:
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = ((stat.S_IFLNK | 0o777) if link else
                                  (stat.S_IFREG | 0o644)) << 16
            z.writestr(info, content)
    return path


#: Member names that leave the archive's folder or are no plain names, in the forms a
#: crafted archive uses: climbing out, absolute (the real test's own path among them), a
#: drive, backslashes, a stream, very long.
HOSTILE_NAMES = ["../v99999.EV5", "../../outside/v99999/v99999.EV5", "{EV5}",
                 "/v99999.EV5", "a/../../b.EV5", "a/./v99999.EV5", "..\\x.EV5",
                 "a\\..\\..\\v99999.EV5", "C:x.EV5", "C:/v99999.EV5", "x.EV5:stream",
                 "{ROOT}/canary.txt", "../canary.txt", "../../canary.txt",
                 "v" * 300 + ".EV5", "a/" * 600 + "v.EV5", "..", "../"]


def test_an_absolute_or_climbing_member_name_is_not_read(place: Place) -> None:
    """``crashfmu metrics abs.zip`` read the files its member names named: a zip whose one
    member is called by the real test's absolute path gave that test's metrics. Refused
    now, and named; the file it names is not read (the junk inside the archive is not a
    test either, so any reading at all would fail differently)."""
    for template in ("{EV5}", "../../outside/v99999/v99999.EV5"):
        archive = _zip(place.root / "abs.zip", [(place.name(template), b"not a test", False)])
        with pytest.raises(PulseFileError, match=r"abs\.zip: the member .* "
                                                 r"(is absolute|has an empty, '\.' or "
                                                 r"'\.\.' part)"):
            read_pulse(archive, channel="93")
        archive.unlink()


def test_a_plain_archive_is_still_read(place: Place) -> None:
    """The same test under plain names, at the top or in a folder, reads as the folder
    does: the check refuses only what it must."""
    expected = read_pulse(place.test, channel="93")
    for prefix in ("", "v99999/"):
        archive = _zip(place.root / "plain.zip", [
            (prefix + f.name, f.read_bytes(), False) for f in sorted(place.test.iterdir())])
        got = read_pulse(archive, channel="93")
        assert (got.time == expected.time).all()
        assert (got.acceleration == expected.acceleration).all()
        assert got.source == f"{archive}:{prefix}v99999.093"
        check_fetched_archive(archive, 99999)  # the fetch check takes it too
        archive.unlink()


_hostile = st.one_of(
    st.sampled_from(HOSTILE_NAMES),
    st.builds(lambda a, b: a + b, st.sampled_from(["../", "/", "..\\", "C:", "a/../../"]),
              st.text(st.sampled_from("./\\:aZ9."), min_size=0, max_size=12)))
_member = st.tuples(_hostile, st.sampled_from([b"", b"not a test", b"../../canary.txt"]),
                    st.booleans())
_plain = st.tuples(st.sampled_from(["v99999.EV5", "v99999.093", "x/v99999.EV5"]),
                   st.sampled_from([b"junk", b"--- INSTRUMENTATION ---\n"]), st.booleans())


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(hostile=st.lists(_member, min_size=1, max_size=3),
       plain=st.lists(_plain, max_size=2), shuffle=st.randoms())
def test_hostile_member_names_touch_nothing_outside(place: Place,
                                                   hostile: list[tuple[str, bytes, bool]],
                                                   plain: list[tuple[str, bytes, bool]],
                                                   shuffle: object) -> None:
    """Any mix of hostile names (symbolic links among them) and plain ones: the pulse
    reader and the fetched-archive check refuse the archive, unpack nothing outside the
    temporary folder, read nothing outside the archive, and leave nothing behind."""
    members = [(place.name(n), c, link) for n, c, link in hostile] + plain
    shuffle.shuffle(members)  # type: ignore[attr-defined]
    archive = _zip(place.root / "outside" / "hostile.zip", members)
    before = place.snapshot()
    with pytest.raises(PulseFileError, match=r"hostile\.zip: "):
        read_pulse(archive, channel="93")
    with pytest.raises(FetchError, match=r"NHTSA test 99999: "):
        check_fetched_archive(archive, 99999)
    assert place.snapshot() == before
    archive.unlink()


def test_a_zip_bomb_is_refused_before_it_is_expanded(place: Place) -> None:
    """100 MB of zeros deflate to about 100 kB (1000 times; channel text deflates 3-10
    times): refused from the headers. The temporary folder's own time stamp shows that
    nothing was made in it, so nothing was unpacked."""
    bomb = place.root / "outside" / "bomb.zip"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("v99999.EV5", b"--- INSTRUMENTATION ---\n")
        with z.open("v99999.093", "w") as member:
            for _ in range(100):
                member.write(bytes(1024 ** 2))
    assert bomb.stat().st_size < 1024 ** 2
    before = place.snapshot()
    with pytest.raises(PulseFileError, match=r"bomb\.zip: the member 'v99999\.093' "
                                             r"unpacks to \d+ times its packed size; at most "
                                             r"100 times is allowed .* \(a zip bomb\?\)"):
        read_pulse(bomb)
    with pytest.raises(FetchError, match=r"may not be unpacked: .*the member "
                                         r"'v99999\.093' unpacks to \d+ times"):
        check_fetched_archive(bomb, 99999)
    assert place.snapshot() == before
    bomb.unlink()


def test_the_total_size_is_capped(place: Place) -> None:
    """The cap on the total [bytes] is a parameter (4 GiB for a read): at 10 kB the plain
    test (three channels of 2000 samples, some 60 kB) is refused, from its headers."""
    archive = _zip(place.root / "total.zip", [(f.name, f.read_bytes(), False)
                                              for f in sorted(place.test.iterdir())])
    with zipfile.ZipFile(archive) as z:
        check_test_archive(z, "total.zip")  # within the 4 GiB of a read
        with pytest.raises(PulseFileError, match=r"total\.zip: unpacks to more than "
                                                 r"0\.00953674 MiB"):
            check_test_archive(z, "total.zip", limit=10_000)
    archive.unlink()


@pytest.mark.parametrize(("extra", "why"), [
    ("v99999\x01.093", "control character"),             # zipped let control characters by
    ("x/" + "\u00e9" * 600 + ".txt", "longer than 1024 bytes"),  # 1204 bytes, 606 characters
    ("V99999.ev5", "twice"),                             # one file on macOS and Windows
    ("v99999/CON.txt", "Windows device name"),
])
def test_a_test_archive_is_held_to_the_fmu_archive_rules(place: Place, extra: str,
                                                         why: str) -> None:
    """The pulse reader and the fetch check refuse by crashfmu.archive's rules, the stricter
    where the two copies differed: bytes, not characters, count; control characters, names
    one on macOS or Windows, and Windows device names are refused."""
    members = [(f.name, f.read_bytes(), False) for f in sorted(place.test.iterdir())]
    archive = _zip(place.root / "strict.zip", [*members, (extra, b"x", False)])
    before = place.snapshot()
    with pytest.raises(PulseFileError, match=why):
        read_pulse(archive, channel="93")
    with pytest.raises(FetchError, match=why):
        check_fetched_archive(archive, 99999)
    assert place.snapshot() == before
    archive.unlink()

"""Records as crash tests deliver them: samples before time zero, 16-character ISO-MME
channel codes with their filter class, test metadata, and NHTSA's EV5 + channel files.

The records are written here in each format around the paper's closed-form pulse, so every
expected number comes from the closed form, not from the code under test. Real NHTSA tests
are not in this repository yet (docs/pulse.md, "Real tests", says why).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from records import INV, PRE, G, T, write_mme, write_nhtsa

from crashfmu import Inversion
from crashfmu.pulse.channel_codes import ChannelCodeError, parse_channel_code
from crashfmu.pulse.filters import cfc_filter
from crashfmu.pulse.metrics import pulse_metrics
from crashfmu.pulse.readers import PulseFileError, read_pulse


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "crashfmu.cli", *args],
                          capture_output=True, text=True, check=False)


# -- time zero ------------------------------------------------------------------------------

def test_metrics_start_at_time_zero_not_at_the_first_sample() -> None:
    """50 ms of standstill-free flight before impact: the crush, t_m and the square waves
    are the closed form's, as if the record began at impact."""
    t = np.concatenate([np.arange(-PRE, 0) * 1e-4, T])
    a = np.concatenate([np.zeros(PRE), INV.history(T).a])
    m = pulse_metrics(t, a, float(INV.speed))
    # Tolerances: the record is sampled at 0.1 ms and integrated with trapezoids; against
    # the closed form that leaves 1e-5 relative in crush and 1e-4 s in t_m (one sample).
    assert m.dynamic_crush == pytest.approx(float(INV.x_max), rel=1e-5)
    assert m.t_zero_velocity == pytest.approx(float(INV.t_max), abs=1e-4)
    assert m.average_square_wave == pytest.approx(float(INV.speed / INV.t_max), rel=2e-3)
    assert m.equivalent_square_wave == pytest.approx(
        float(INV.speed ** 2 / (2 * INV.x_max)), rel=1e-5)
    assert m.t0 == 0.0
    assert m.pre_impact_samples == PRE
    assert m.pre_impact_offset == 0.0
    # Counting from the first sample instead, as before, the car travels 50 ms at v0
    # first: 0.69 m more "crush". That is the defect this guards against.
    assert pulse_metrics(t - t[0], a, float(INV.speed)).dynamic_crush == pytest.approx(
        float(INV.x_max) + 0.05 * float(INV.speed), rel=1e-4)


def test_time_zero_between_samples_is_interpolated() -> None:
    """Samples at +-0.05 ms around zero: the record starts at t = 0 exactly, where the
    acceleration is interpolated; the crush still matches the closed form."""
    t = np.arange(-PRE, T.size) * 1e-4 + 0.5e-4
    a = np.where(t < 0, 0.0, INV.history(np.maximum(t, 0.0)).a)
    m = pulse_metrics(t, a, float(INV.speed))
    assert m.t0 == 0.0
    assert m.pre_impact_samples == PRE
    # The samples are shifted by half a step against the closed form's own grid, which
    # the trapezoids follow to about 1e-5 relative.
    assert m.dynamic_crush == pytest.approx(float(INV.x_max), rel=2e-5)


def test_pre_impact_offset_is_reported_and_warned() -> None:
    """A sensor offset of 0.2 g, before and after impact: the mean before t = 0 is the
    offset to rounding; carried to t_m it is 0.2 g x 72 ms = 0.14 m/s, 1 % of v0."""
    t = np.concatenate([np.arange(-PRE, 0) * 1e-4, T])
    a = np.concatenate([np.zeros(PRE), INV.history(T).a]) + 0.2 * G
    m = pulse_metrics(t, a, float(INV.speed))
    assert m.pre_impact_offset == pytest.approx(0.2 * G, rel=1e-12)
    assert m.pre_impact_bias is not None
    assert m.t_zero_velocity is not None
    assert m.pre_impact_bias == pytest.approx(0.2 * G * m.t_zero_velocity, rel=1e-12)
    warning = m.offset_warning()
    assert warning is not None
    assert "+0.2 g over 500 samples" in warning
    # 0.02 g shifts the velocity by 0.1 % of v0: no warning.
    quiet = pulse_metrics(t, a - 0.18 * G, float(INV.speed))
    assert quiet.offset_warning() is None


def test_unsorted_samples_before_time_zero_are_refused() -> None:
    """The split at time zero needs sorted times: disorder before impact is refused, not
    silently dropped with the lead-in."""
    t = np.array([-0.01, -0.02, 0.0, 0.01, 0.02])
    with pytest.raises(ValueError, match="time must increase from sample to sample"):
        pulse_metrics(t, -np.ones(5), 10.0)


def test_cli_filters_the_whole_record_then_starts_at_time_zero(tmp_path: Path) -> None:
    """CFC 60 over the whole record (50 ms of lead-in) and metrics from t = 0: the peak and
    crush of the filtered closed-form pulse, against the closed form."""
    test = write_mme(tmp_path, pre_impact=PRE)
    done = _cli("metrics", str(test), "--cfc", "60", "--json")
    assert done.returncode == 0, done.stderr
    metrics = json.loads(done.stdout)["metrics"]
    # The loading half sine lasts 72 ms, far below CFC 60's 100 Hz corner, so the filter
    # takes little off it: 0.5 % of the peak and 1e-4 relative in crush bound what it
    # does, with room for the kink at t_m where the unloading branch starts.
    peak = float(INV.history(np.array([float(INV.t_max)])).a[0])
    assert metrics["peak_deceleration"]["value"] * G == pytest.approx(-peak, rel=5e-3)
    assert metrics["dynamic_crush"]["value"] == pytest.approx(float(INV.x_max), rel=1e-4)
    # The zero-phase filter runs backwards too, so it spreads the onset of the pulse a few
    # ms before t = 0; averaged over the 50 ms lead-in that is 3e-4 g, bounded at 1e-3 g.
    # That it is not zero shows the lead-in went through the filter: cut off before
    # filtering, those samples would still be the record's exact zeros.
    assert 1e-5 < abs(metrics["pre_impact_offset"]["value"]) < 1e-3
    assert json.loads(done.stdout)["v0_source"].startswith("Velocity test object 1")


# -- channel codes ------------------------------------------------------------------------

def test_channel_code_fields() -> None:
    code = parse_channel_code("10VEHCCG0000ACXD")
    assert (code.test_object, code.position, code.main_location, code.fine_location_1,
            code.fine_location_2, code.fine_location_3, code.dimension, code.direction,
            code.filter_class) == ("1", "0", "VEHC", "CG", "00", "00", "AC", "X", "D")
    assert code.cfc == 60
    assert code.filtered
    assert code.axis == "longitudinal"
    assert code.is_vehicle_longitudinal_acceleration()
    expected = {"A": (1000, True), "B": (600, True), "C": (180, True), "D": (60, True),
                "0": (None, False), "P": (None, False), "1": (None, True)}
    for letter, (cfc, filtered) in expected.items():
        c = parse_channel_code("10VEHCCG0000ACX" + letter)
        assert (c.cfc, c.filtered) == (cfc, filtered), letter
    assert parse_channel_code("10VEHCCG0000ACXK").filtered is None  # not an ISO class
    assert not parse_channel_code("10VEHCCG0000AC1P").j211_sign
    with pytest.raises(ChannelCodeError, match=r"has 14 characters; an ISO/TS 13499 code "
                                               r"has 16"):
        parse_channel_code("10VEHC0000ACXP")


@pytest.mark.parametrize(("letter", "cfc", "filtered"), [
    ("0", None, False), ("P", None, False), ("C", 180, True), ("D", 60, True)])
def test_reader_reads_the_filter_class_from_position_16(tmp_path: Path, letter: str,
                                                       cfc: int | None,
                                                       filtered: bool) -> None:
    """The old reader took position 14, the "C" of "AC", and called every channel CFC
    180; the filter class is the 16th character."""
    p = read_pulse(write_mme(tmp_path, code="10VEHCCG0000ACX" + letter))
    assert (p.cfc, p.filtered) == (cfc, filtered)


def test_reader_prefers_the_cg_and_says_which(tmp_path: Path) -> None:
    """Two vehicle X accelerations (CG and a B-pillar) and a head one: the CG is chosen,
    and the note says so and counts the other candidate."""
    other = -np.ones(50)
    test = write_mme(tmp_path, code="10VEHCCG0000ACXP",
                     extra={"10VEHCBPLE00ACXP": other, "11HEADCG00H3ACXA": other})
    p = read_pulse(test)
    assert p.channel == "10VEHCCG0000ACXP"
    assert "chose 10VEHCCG0000ACXP" in p.choice_note
    assert "at the CG" in p.choice_note
    assert "1 other candidate" in p.choice_note
    assert read_pulse(test, channel="BPLE").acceleration.size == 50
    # No CG channel: the B-pillar one is taken, and the note says it is not the CG.
    lone = write_mme(tmp_path / "b", code="11HEADCG00H3ACXA",
                     extra={"10VEHCBPLE00ACXP": other})
    assert "not at the CG" in read_pulse(lone).choice_note


def test_a_code_that_is_not_16_characters_is_not_guessed(tmp_path: Path) -> None:
    test = write_mme(tmp_path, code="10VEHC0000ACXP")
    with pytest.raises(PulseFileError, match=r"a vehicle longitudinal acceleration channel "
                                             r".* not found; the test has TEST01\.001: "
                                             r"10VEHC0000ACXP"):
        read_pulse(test)
    p = read_pulse(test, channel="10VEHC0000ACXP")
    assert p.filtered is None
    assert "not a 16-character" in p.filter_note


def test_a_test_of_many_channels_lists_a_few(tmp_path: Path) -> None:
    """Real tests carry hundreds of channels: the message lists twelve and counts the rest,
    and lists the vehicle accelerations alone when there are any."""
    heads = {f"11HEAD{n:02d}00H3ACXA": -np.ones(5) for n in range(30)}
    test = write_mme(tmp_path, code="11HEADCG00H3ACXA", extra=heads)
    with pytest.raises(PulseFileError, match=r"the test has TEST01\.001: 11HEADCG00H3ACXA, "
                                             r".* and 20 more \(choose one with --channel\)"):
        read_pulse(test)
    with pytest.raises(PulseFileError, match=r"its vehicle accelerations are TEST01\.003: "
                                             r"10VEHCBPLE00AC1P \(choose"):
        read_pulse(write_mme(tmp_path / "b", code="11HEADCG00H3ACXA",
                             extra={"10VEHCBPLE00AC1P": -np.ones(5), **heads}),
                   channel="CHST")


@pytest.mark.slow
def test_filtering_a_filtered_channel_twice_is_refused(tmp_path: Path) -> None:
    test = write_mme(tmp_path, code="10VEHCCG0000ACXD", pre_impact=PRE)
    done = _cli("metrics", str(test), "--cfc", "60")
    assert done.returncode == 2
    assert "already filtered (CFC 60 (filter class 'D' of 10VEHCCG0000ACXD))" in done.stderr
    assert "--refilter" in done.stderr
    assert "Traceback" not in done.stderr
    # As read, the data's own CFC 60 is reported; --refilter filters again, on purpose.
    as_read = _cli("metrics", str(test))
    assert as_read.returncode == 0
    assert "filter: CFC 60 in the data" in as_read.stdout
    again = _cli("metrics", str(test), "--cfc", "60", "--refilter")
    assert again.returncode == 0, again.stderr
    assert "over data already filtered" in again.stdout


# -- metadata and JSON ----------------------------------------------------------------------

def test_invert_takes_mass_and_speed_from_the_test_and_says_so(tmp_path: Path) -> None:
    test = write_mme(tmp_path, mass=1234.0, pre_impact=PRE)
    done = _cli("invert", "--pulse", str(test), "--json")
    assert done.returncode == 0, done.stderr
    payload = json.loads(done.stdout)
    assert payload["mass"] == {"value": 1234.0, "unit": "kg",
                               "source": "Mass test object 1 (1234 kg) in TEST01.mme"}
    assert payload["v0"]["source"].startswith("Velocity test object 1")
    # The read-off model is the closed form that made the record (1e-4: the sampling).
    assert payload["read_off"]["x_max"]["value"] == pytest.approx(float(INV.x_max), rel=1e-4)
    # k = m omega^2 with the file's mass, not the 1500 kg default.
    omega = payload["read_off"]["omega"]["value"]
    assert payload["read_off"]["k"]["value"] == pytest.approx(1234.0 * omega ** 2, rel=1e-9)
    # The record is the model itself, sampled at 0.1 ms: all three R^2 are above 99.9 %
    # (acceleration the lowest, from the kink at t_m falling between samples).
    for fit in ("velocity", "displacement", "acceleration"):
        assert payload["r2_read_off"][fit] > 0.999
    override = json.loads(_cli("invert", "--pulse", str(test), "--mass", "1500",
                               "--speed", "50km/h", "--json").stdout)
    assert override["mass"]["source"] == "--mass"
    assert override["v0"]["source"] == "--speed"
    silent = _cli("invert", "--pulse", str(write_mme(tmp_path / "b")))
    assert silent.returncode == 0
    assert "does not state the test mass" in silent.stderr
    assert "mass 1500 kg from the default" in silent.stdout


# -- NHTSA ----------------------------------------------------------------------------------

def test_nhtsa_test_is_read_from_its_own_files(tmp_path: Path) -> None:
    test = write_nhtsa(tmp_path / "v99999")
    p = read_pulse(test / "v99999.EV5")
    assert p.channel == "curve 93: VEHICLE CG X"
    assert "at the CG" in p.choice_note
    assert "1 other X accelerometer" in p.choice_note
    assert p.time[0] == pytest.approx(-0.05, abs=1e-12)
    m = pulse_metrics(p.time, p.acceleration, float(INV.speed))
    # 9 significant digits in g in the file, the 0.1 ms sampling: 1e-5 relative in crush.
    assert m.dynamic_crush == pytest.approx(float(INV.x_max), rel=1e-5)
    assert read_pulse(test, channel="1").channel == "curve 1: LEFT REAR SEAT CROSSMEMBER X"
    no_cg = write_nhtsa(tmp_path / "b", with_cg=False)
    assert "rear seat crossmember" in read_pulse(no_cg).choice_note


def test_nhtsa_files_linked_outside_the_test_are_read_and_said(tmp_path: Path) -> None:
    """As an ISO-MME test's files (record.outside_test): a channel file or the EV5 file
    that links outside the test's folder is read, and the pulse's note says so, the link
    and where it points; a link inside the test is read without a note; a loop of links
    is refused. A channel file linked out was read with no word, and a loop was "no such
    file"."""
    test = write_nhtsa(tmp_path / "test")
    inside = read_pulse(test)
    channel = test / "v99999.093"
    outside = tmp_path / "elsewhere.093"
    channel.replace(outside)
    channel.symlink_to(outside)
    said = (f"{channel} is read through a link to '{outside}' ({outside}), outside the "
            f"test's folder {test}")
    linked = read_pulse(test)
    assert linked.choice_note == f"{inside.choice_note}; {said}"
    assert (linked.acceleration == inside.acceleration).all()
    # Two curves averaged: the one linked out is said, the other not.
    assert read_pulse(test, channel="1+93").choice_note == said
    ev5 = test / "v99999.EV5"
    elsewhere = tmp_path / "other" / "v99999.EV5"
    elsewhere.parent.mkdir()
    ev5.replace(elsewhere)
    ev5.symlink_to(elsewhere)
    assert read_pulse(ev5).choice_note == (
        f"{inside.choice_note}; {ev5} is read through a link to '{elsewhere}' "
        f"({elsewhere}), outside the test's folder {test}; {said}")
    kept = test / "kept.093"
    outside.replace(kept)
    channel.unlink()
    channel.symlink_to(kept.name)  # inside the test
    elsewhere.replace(ev5)
    assert read_pulse(test).choice_note == inside.choice_note
    channel.unlink()
    channel.symlink_to(channel.name)  # a link to itself
    with pytest.raises(PulseFileError, match=rf"^{channel} is a link that resolves to no "
                                             rf"file \(a loop of links\)"):
        read_pulse(test)
    channel.unlink()
    kept.replace(channel)
    ev5.unlink()
    ev5.symlink_to(ev5.name)
    with pytest.raises(PulseFileError, match=rf"^{ev5} is a link that resolves to no "
                                             rf"file \(a loop of links\)"):
        read_pulse(ev5)


def test_a_test_file_linked_to_no_file_is_refused_naming_the_link(tmp_path: Path) -> None:
    """A test's file that is a link to a file not there (a git-annex dataset whose content
    was not fetched, a file moved away): the .mme, an ISO-MME channel file, the EV5 file,
    an NHTSA channel file. It was "cannot be read (No such file or directory)" of a path
    that the folder lists, with no word of the link or where it points."""
    mme_test, nhtsa_test = write_mme(tmp_path / "mme"), write_nhtsa(tmp_path / "nhtsa")
    for file, given in ((mme_test / "TEST01.mme", mme_test),
                        (mme_test / "Channel" / "TEST01.002", mme_test),
                        (nhtsa_test / "v99999.EV5", nhtsa_test / "v99999.EV5"),
                        (nhtsa_test / "v99999.093", nhtsa_test)):
        kept = file.with_name(file.name + ".kept")
        file.replace(kept)
        gone = tmp_path / "annex" / file.name
        file.symlink_to(gone)
        with pytest.raises(PulseFileError, match=(
                rf"^{re.escape(str(file))} is a link to {re.escape(repr(str(gone)))} "
                rf"\({re.escape(str(gone))}\), which is no file: copy the test's file in its "
                rf"place \(in a git-annex or DataLad dataset, get its content first")):
            read_pulse(given)
        file.unlink()
        kept.replace(file)
        read_pulse(given)  # (as it was, the test reads)


def test_cli_on_an_nhtsa_test(tmp_path: Path) -> None:
    test = write_nhtsa(tmp_path / "v99999")
    done = _cli("metrics", str(test / "v99999.EV5"), "--channel", "93", "--speed",
                "50km/h", "--cfc", "60")
    assert done.returncode == 0, done.stderr
    crush = next(ln for ln in done.stdout.splitlines() if ln.split()[:1] == ["dynamic_crush"])
    assert crush.split()[2] == "mm"  # people read crush in mm; the JSON has it in m
    assert float(crush.split()[1]) * 1e-3 == pytest.approx(float(INV.x_max), rel=1e-4)
    assert "does not state the impact speed" in _cli("metrics", str(test)).stderr


@pytest.mark.parametrize(("damage", "message"), [
    ("units", r"curve 93 is in 'NWT', not an acceleration unit"),
    ("channel file", r"v99999\.093: no such file; v99999\.EV5 lists curve 93"),
    ("row", r"v99999\.EV5 line 6: 3 field\(s\) where an INSTRUMENTATION row has at least 8"),
    ("curve", r"curve 7 not found; its vehicle accelerometers are curve 1: "),
    ("sample", r"v99999\.093 line 3: '0.5 x' is not a time \[s\] and a value"),
])
def test_broken_nhtsa_test_is_refused(tmp_path: Path, damage: str, message: str) -> None:
    test = write_nhtsa(tmp_path / "v99999", units="NWT" if damage == "units" else "G'S")
    ev5 = test / "v99999.EV5"
    channel: str | None = "93"
    if damage == "channel file":
        (test / "v99999.093").unlink()
    elif damage == "row":
        lines = ev5.read_text().splitlines()
        lines.insert(5, "1|5|AC")
        ev5.write_text("\n".join(lines) + "\n")
    elif damage == "curve":
        channel = "7"
    elif damage == "sample":
        lines = (test / "v99999.093").read_text().splitlines()
        lines[2] = "0.5 x"
        (test / "v99999.093").write_text("\n".join(lines) + "\n")
    with pytest.raises(PulseFileError, match=message):
        read_pulse(ev5, channel=channel)


def test_closed_form_is_what_the_nhtsa_record_inverts_to(tmp_path: Path) -> None:
    """The whole chain on an NHTSA-format record: CFC 60 over the whole record, inversion
    from t = 0, against the closed form that made it."""
    from crashfmu.pulse.inversion import invert_pulse

    p = read_pulse(write_nhtsa(tmp_path / "v99999"))
    result = invert_pulse(p.time, cfc_filter(p.time, p.acceleration, 60), 1500.0,
                          float(INV.speed), fit=False)
    model: Inversion = result.read_off
    # CFC 60 rounds the half-sine's corners at t = 0 and t_end a little: 1e-4 relative
    # in x_max and 1e-2 in e are what it moves them on this pulse.
    assert float(model.x_max) == pytest.approx(float(INV.x_max), rel=1e-4)
    assert float(model.e) == pytest.approx(float(INV.e), rel=1e-2)


# -- archives -------------------------------------------------------------------------------

def _zip(folder: Path, archive: Path) -> Path:
    import zipfile

    with zipfile.ZipFile(archive, "w") as z:
        for file in sorted(folder.rglob("*")):
            if file.is_file():
                z.write(file, file.relative_to(folder.parent))
    return archive


def test_tests_are_read_from_their_zip_archives(tmp_path: Path) -> None:
    """NHTSA hands tests out zipped: the archive reads as the folder does, and names the
    member the samples came from."""
    mme = write_mme(tmp_path / "iso", pre_impact=PRE, mass=1500.0)
    nhtsa = write_nhtsa(tmp_path / "nhtsa" / "v99999")
    for folder, member in ((mme, "TEST01/Channel/TEST01.001"), (nhtsa, "v99999/v99999.093")):
        unpacked = read_pulse(folder)
        packed = read_pulse(_zip(folder, tmp_path / f"{folder.name}.zip"))
        np.testing.assert_array_equal(packed.time, unpacked.time)
        np.testing.assert_array_equal(packed.acceleration, unpacked.acceleration)
        assert packed.source == f"{tmp_path / folder.name}.zip:{member}"
        assert (packed.mass, packed.v0) == (unpacked.mass, unpacked.v0)
    # A missing channel inside an archive names the archive's member, not a temporary
    # folder that no longer exists.
    (nhtsa / "v99999.093").unlink()
    with pytest.raises(PulseFileError, match=r"nhtsa\.zip:v99999/v99999\.093: no such file"):
        read_pulse(_zip(nhtsa, tmp_path / "nhtsa.zip"))


def test_broken_archives_are_refused(tmp_path: Path) -> None:
    junk = tmp_path / "junk.zip"
    junk.write_text("not a zip\n")
    with pytest.raises(PulseFileError, match=r"junk\.zip: not a zip archive"):
        read_pulse(junk)
    other = tmp_path / "other"
    other.mkdir()
    (other / "readme.txt").write_text("no test here\n")
    with pytest.raises(PulseFileError, match=r"holds no \.EV5 file \(NHTSA\) and no \.mme"):
        read_pulse(_zip(other, tmp_path / "other.zip"))


# -- what read_text reads -------------------------------------------------------------------

def test_read_text_refuses_a_named_pipe_without_waiting_on_it(tmp_path: Path) -> None:
    """A FIFO with no writer: opened blocking, the read waits forever; it is refused at
    once, saying what the path is. The read runs in a thread given 5 s (it takes well under
    a millisecond; 5 s is room for a loaded machine), so that a hang fails the test."""
    import os
    import threading

    from crashfmu.pulse.record import read_text

    fifo = tmp_path / "pulse.csv"
    os.mkfifo(fifo)
    outcome: list[BaseException | str] = []

    def read() -> None:
        try:
            outcome.append(read_text(fifo))
        except BaseException as error:  # noqa: BLE001 (handed to the test's thread)
            outcome.append(error)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(5.0)
    if reader.is_alive():  # a writer that closes at once lets the blocked read end
        os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        reader.join(5.0)
        pytest.fail("read_text waited on a named pipe")
    assert isinstance(outcome[0], PulseFileError)
    assert str(outcome[0]) == (f"{fifo} is a named pipe (FIFO), not a file: a pulse, a "
                               f"test file and a channel must be regular files")


def test_read_text_refuses_a_link_to_a_device(tmp_path: Path) -> None:
    """A device behind a link (/dev/zero would fill the memory if read whole; /dev/null
    stands for it here, empty, so the old code returns "" rather than running away) is
    refused, naming the path as given (the link) and what it is."""
    from crashfmu.pulse.record import read_text

    link = tmp_path / "pulse.csv"
    link.symlink_to("/dev/null")
    with pytest.raises(PulseFileError, match=rf"^{link} is a character device"):
        read_text(link)


def test_read_text_refuses_a_file_over_its_cap_and_reads_a_header_of_one(
        tmp_path: Path) -> None:
    """A file one byte over ``TEXT_BYTES`` (sparse: it takes no disk) is refused by its
    size, before anything is read; its first lines can still be read as a header."""
    from crashfmu.pulse import record
    from crashfmu.pulse.record import read_text

    big = tmp_path / "big.csv"
    with big.open("wb") as out:
        out.write(b"time [ms],acceleration [g]\n0,-1\n")
        out.truncate(64 * 1024 ** 2 + 1)  # the cap, TEXT_BYTES, and one byte
    with pytest.raises(PulseFileError, match=r"big\.csv is larger than 64 MiB .*"
                                             r"\(67108865 bytes\)"):
        read_text(big)
    assert read_text(big, head=getattr(record, "HEADER_BYTES", 0)).startswith("time [ms]")


def test_an_nhtsa_sample_that_overflows_in_si_units_is_refused_naming_the_line(
        tmp_path: Path) -> None:
    """1e308 G is finite as written and infinite in m/s2: refused naming the channel file's
    line and the value as written."""
    test = write_nhtsa(tmp_path / "test")
    channel = test / "v99999.093"
    lines = channel.read_text().splitlines()
    lines[600] = lines[600].split("\t")[0] + "\t1e308"
    channel.write_text("\n".join(lines) + "\n")
    with pytest.raises(PulseFileError) as refused:
        read_pulse(test, channel="93")
    assert str(refused.value) == (
        f"{channel} line 601: acceleration 1e308 G'S overflows in SI units (m/s2): it is no "
        f"finite number there, and no crash record's acceleration is near that size")

"""`stylize bvh info | convert | retarget`."""

import subprocess
import sys

import numpy as np
import pytest

from motion import bvh
from motion.paths import REPO_ROOT, samples_dir
from service.cli import main
from tests.motion.test_bvh import TWO_JOINTS

XIA = samples_dir() / "bvh" / "xia_neutral_16_000.bvh"
XIA_OTHER = samples_dir() / "bvh" / "xia_old_13_000.bvh"


def run_ok(capsys, *argv) -> str:
    assert main([str(a) for a in argv]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    return captured.out


def run_error(capsys, *argv) -> str:
    """The command fails with one line on stderr and a non-zero status."""
    status = main([str(a) for a in argv])
    captured = capsys.readouterr()
    assert status != 0
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("stylize: error: ")
    return lines[0]


def test_info(capsys):
    out = run_ok(capsys, "bvh", "info", XIA)
    fields = dict(line.split(":", 1) for line in out.strip().splitlines())
    fields = {k.strip(): v.strip() for k, v in fields.items()}
    assert fields["rig"] == "cmu"
    assert fields["joints"] == "31"
    assert fields["frames"] == "150"
    assert float(fields["fps"]) == pytest.approx(120, rel=1e-3)
    assert fields["duration"] == "1.250 s"
    assert fields["units (guess)"].startswith("CMU units")
    contact = fields["contact ratio"]
    assert "of frames with a foot down" in contact and "Foot_L" in contact
    ratio = float(contact.split()[0])
    assert 0 < ratio <= 1


def test_info_unrecognised_rig_still_reports(capsys, tmp_path):
    path = tmp_path / "two.bvh"
    path.write_text(TWO_JOINTS)
    out = run_ok(capsys, "bvh", "info", path)
    assert "rig:           not recognised" in out and "missing joints" in out
    assert "frames:        2" in out
    assert "contact ratio: n/a" in out


def test_convert_and_resample(capsys, tmp_path):
    same = tmp_path / "same.bvh"
    out = run_ok(capsys, "bvh", "convert", XIA, "-o", same)
    assert str(same) in out
    original, again = bvh.load(XIA), bvh.load(same)
    assert again.skeleton.names == original.skeleton.names
    np.testing.assert_allclose(again.root_translation, original.root_translation, atol=1e-5)

    low = tmp_path / "low.bvh"
    run_ok(capsys, "bvh", "convert", XIA, "-o", low, "--fps", "30")
    m = bvh.load(low)
    assert m.fps == pytest.approx(30)
    assert m.num_frames == 38


def test_retarget_to_canonical_and_back(capsys, tmp_path):
    from motion import rigs

    canonical = tmp_path / "canonical.bvh"
    run_ok(capsys, "bvh", "retarget", XIA, "--to", "canonical", "-o", canonical)
    m = bvh.load(canonical)
    assert m.skeleton.names == rigs.CANONICAL_NAMES
    assert m.num_frames == 150

    back = tmp_path / "back.bvh"
    run_ok(capsys, "bvh", "retarget", canonical, "--to", XIA_OTHER, "-o", back)
    assert bvh.load(back).skeleton.names == bvh.load(XIA_OTHER).skeleton.names


def test_errors_are_one_line(capsys, tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text(TWO_JOINTS.replace("1 2 3 0 0 0", "1 2 3 0 zero 0"))
    line = run_error(capsys, "bvh", "info", bad)
    assert "line 19" in line and "non-numeric" in line

    assert "No such file" in run_error(capsys, "bvh", "info", tmp_path / "missing.bvh")
    out = tmp_path / "out.bvh"
    assert "frame rate" in run_error(capsys, "bvh", "convert", XIA, "-o", out, "--fps", "0")
    assert "does not exist" in run_error(
        capsys, "bvh", "convert", XIA, "-o", tmp_path / "nowhere" / "out.bvh"
    )
    assert "--to takes" in run_error(capsys, "bvh", "retarget", XIA, "--to", "cmu", "-o", out)

    two = tmp_path / "two.bvh"
    two.write_text(TWO_JOINTS)
    assert "missing joints" in run_error(
        capsys, "bvh", "retarget", two, "--to", "canonical", "-o", out
    )
    assert not out.exists()


def test_error_from_the_console_has_no_traceback(tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_bytes(b"HIERARCHY\nROOT \xff\n")
    result = subprocess.run(
        [sys.executable, "-m", "service.cli", "bvh", "info", str(bad)],
        capture_output=True,
        text=True,
        cwd=REPO_ROOT,
        timeout=120,
    )
    assert result.returncode != 0
    assert "Traceback" not in result.stderr
    assert result.stderr.strip() == "stylize: error: line 2: not UTF-8 text (byte 0xff)"
    assert result.stdout == ""


def test_bvh_info_reports_the_up_axis_and_converts_before_guessing_units(tmp_path, capsys):
    from tests.motion import variants as V

    zup = tmp_path / "zup.bvh"
    zup.write_text(bvh.dumps(V.turned(bvh.load(XIA), V.TURNS["Z"])))
    assert main(["bvh", "info", str(zup)]) == 0
    out = capsys.readouterr().out
    assert "up axis:       Z (from the motion)" in out
    assert "units (guess): CMU units" in out  # not "inches", as the Z-up file read Y-up was
    assert "of frames with a foot down" in out
    assert main(["bvh", "info", str(zup), "--up", "y"]) == 0
    assert "up axis:       Y\n" in capsys.readouterr().out


def test_version_and_a_reader_that_goes_away():
    result = subprocess.run(
        [sys.executable, "-m", "service.cli", "--version"],
        capture_output=True,
        text=True,
        cwd=REPO_ROOT,
        timeout=120,
    )
    assert result.returncode == 0 and result.stdout.startswith("stylize ")
    # `stylize bvh info F | head -1`: no traceback when the pipe closes early
    info = subprocess.Popen(
        [sys.executable, "-m", "service.cli", "bvh", "info", str(XIA)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=REPO_ROOT,
    )
    assert info.stdout is not None and info.stderr is not None
    info.stdout.close()  # the reader goes away before the first line (imports take ~1 s)
    err = info.stderr.read().decode()
    assert info.wait(timeout=120) in (0, 141)  # 141: quiet, as a tool killed by SIGPIPE
    assert "Traceback" not in err and "BrokenPipe" not in err, err

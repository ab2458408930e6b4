"""stylize compare: reports side by side, and the style accuracy's difference to the first
report with its spread over held-out takes."""

import json

from model.training.compare import compare_reports, style_difference


def _report(right_z: int, lean: float) -> dict:
    per_take = {"a": {"w": [3, 3], "x": [0, 3]}, "b": {"y": [2, 2], "z": [right_z, 2]}}
    right = sum(r for takes in per_take.values() for r, _ in takes.values())
    return {
        "summary": {
            "values": {
                "style_accuracy_3d": right / 10,
                "upright_walk_added_lean_deg": {"sad": lean},
                "content_mpjpe_cm": None,
            }
        },
        "style_accuracy": {"transfer_3d_per_take": per_take},
    }


def test_compare_puts_reports_side_by_side_with_the_style_difference():
    text = compare_reports([("base", _report(1, 9.1)), ("new", _report(2, 12.0))])
    lines = text.splitlines()
    assert lines[0].split() == ["figure", "base", "new"]
    style = next(line for line in lines if line.startswith("style_accuracy_3d *"))
    assert style.split()[2:] == ["0.600", "0.700"]  # a target's row is marked with *
    assert "sad 9.1" in text and "sad 12.0" in text
    # One pair more of take z: +0.1, and over draws of the takes between 0 and 0.2.
    assert lines[-1].endswith("+0.100 (90 %: +0.000..+0.200)")


def test_style_difference_needs_the_same_pairs_and_per_take_counts():
    other = _report(1, 0.0)
    other["style_accuracy"]["transfer_3d_per_take"]["b"]["z"] = [1, 3]
    assert style_difference(_report(1, 0.0), other) == "(other pairs)"
    older = _report(1, 0.0)
    del older["style_accuracy"]["transfer_3d_per_take"]
    assert style_difference(_report(1, 0.0), older) == ""


def test_stylize_compare_reads_report_files_and_refuses_others(tmp_path, capsys):
    from service.cli import main

    (tmp_path / "base").mkdir()
    (tmp_path / "base" / "report.json").write_text(json.dumps(_report(1, 9.1)))
    (tmp_path / "new_8k.json").write_text(json.dumps(_report(2, 9.1)))
    assert main(["compare", str(tmp_path / "base/report.json"), str(tmp_path / "new_8k.json")]) == 0
    assert capsys.readouterr().out.splitlines()[0].split() == ["figure", "base", "new_8k"]
    (tmp_path / "log.json").write_text("[1, 2]")
    assert main(["compare", str(tmp_path / "log.json")]) == 2
    assert "log.json is not a report of stylize evaluate" in capsys.readouterr().err

"""Reports of `stylize evaluate` side by side (`stylize compare`): the summary's figures, one
column per report, and for the held-out style accuracy each report's difference to the first
with how far it could move with other held-out takes (`evaluate.take_spread`, both models
drawn with the same takes). Pure: reports in, text out."""

from __future__ import annotations

from model.training.evaluate import TARGETS, take_spread


def _cell(value) -> str:
    if isinstance(value, dict):
        return ", ".join(f"{k} {float(v):.1f}" for k, v in value.items())
    if value is None:
        return ""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return f"{value:.3f}"
    return str(value)


def style_difference(report: dict, baseline: dict) -> str:
    """'+0.012 (90 %: -0.020..+0.041)': the style accuracy's difference to the baseline and
    the 5th-95th percentile of that difference over draws of the held-out takes; '' where a
    report has no per-take counts (written before they were) or its pairs differ."""
    a = report.get("style_accuracy", {}).get("transfer_3d_per_take")
    b = baseline.get("style_accuracy", {}).get("transfer_3d_per_take")
    if not a or not b:
        return ""
    try:
        spread = take_spread(a, baseline=b)
    except ValueError:
        return "(other pairs)"
    diff = (
        report["summary"]["values"]["style_accuracy_3d"]
        - baseline["summary"]["values"]["style_accuracy_3d"]
    )
    return f"{diff:+.3f} (90 %: {spread['p05']:+.3f}..{spread['p95']:+.3f})"


def compare_reports(named: list[tuple[str, dict]]) -> str:
    """A plain-text table: a row per summary figure (the targets' marked with *), a column
    per report, then the style accuracy's differences to the first report."""
    keys: list[str] = []
    for _, report in named:
        keys += [k for k in report["summary"]["values"] if k not in keys]
    rows = [["figure"] + [name for name, _ in named]]
    for key in keys:
        label = f"{key} *" if key in TARGETS else key
        rows.append([label] + [_cell(r["summary"]["values"].get(key)) for _, r in named])
    baseline = named[0][1]
    rows.append(
        [f"style_accuracy_3d - {named[0][0]}", ""]
        + [style_difference(r, baseline) for _, r in named[1:]]
    )
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) for row in rows]
    return "\n".join(line.rstrip() for line in lines)

"""The web page's DOM-free modules run in Node (no browser): the zip reader that opens the
variations (service/static/zip.js) on zips the service writes, and the timeline editor's
checks (service/static/timeline.js)."""

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from model import pipeline

STATIC = Path(__file__).resolve().parents[2] / "service" / "static"


def node(script: str) -> str:
    executable = shutil.which("node")
    if executable is None:
        pytest.fail("Node.js (Debian's nodejs) is needed for the page's module tests")
    result = subprocess.run(
        [executable, "--input-type=module", "-e", script],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=STATIC,
    )
    assert result.returncode == 0, result.stderr
    return result.stdout


def test_the_page_reads_the_variations_zip(tmp_path):
    files = [(f"variation_{i:02d}.bvh", (f"HIERARCHY {i}\n" * (50 + i)).encode()) for i in (1, 2)]
    files.append(("empty.txt", b""))
    archive = tmp_path / "variations.zip"
    archive.write_bytes(pipeline.zip_bytes(files))
    out = node(
        f"""
        import {{ readFileSync }} from "node:fs";
        import {{ readZip }} from "{(STATIC / "zip.js").as_uri()}";
        const files = await readZip(readFileSync({json.dumps(str(archive))}));
        const text = new TextDecoder();
        console.log(JSON.stringify(files.map((f) => [f.name, text.decode(f.data)])));
        try {{ await readZip(new Uint8Array(100)); }} catch (e) {{ console.log(e.message); }}
        """
    )
    lines = out.strip().splitlines()
    assert json.loads(lines[0]) == [[n, d.decode()] for n, d in files]
    assert "not a zip archive" in lines[1]


@pytest.mark.parametrize(
    ("rows", "answer"),
    [
        (
            [
                {"start": "2.5", "style": "sad", "blend": "1"},
                {"start": "0", "style": "proud", "blend": "0.5"},
            ],
            [
                {"start": 0, "style": "proud", "blend": 0.5},
                {"start": 2.5, "style": "sad", "blend": 1},
            ],
        ),
        ([], "Add at least one segment"),
        ([{"start": "1", "style": "sad", "blend": "0.5"}], "The first segment must start at 0 s."),
        (
            [
                {"start": "0", "style": "sad", "blend": "0.5"},
                {"start": "0.5", "style": "proud", "blend": "0.5"},
            ],
            "Segment 1: lasts 0.50 s",
        ),
        ([{"start": "0", "style": "", "blend": "0.5"}], "Segment 1: pick a style."),
        ([{"start": "0", "style": "sad", "blend": "-1"}], "blend must be >= 0 s"),
    ],
)
def test_the_timeline_editor_checks_its_segments(rows, answer):
    out = node(
        f"""
        import {{ timelineSegments }} from "{(STATIC / "timeline.js").as_uri()}";
        try {{ console.log(JSON.stringify(timelineSegments({json.dumps(rows)}))); }}
        catch (e) {{ console.log("error: " + e.message); }}
        """
    )
    if isinstance(answer, list):
        assert json.loads(out) == answer
    else:
        assert out.startswith("error: ") and answer in out

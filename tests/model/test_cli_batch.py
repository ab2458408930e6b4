"""`stylize transfer` as a pipeline tool: stdin/stdout, batch mode with a summary, glTF by
suffix, the shared option checks (exit 2, as the API's 422) and the documented exit codes."""

import subprocess
import sys

import pygltflib as G
import pytest

from motion import bvh, gltf
from motion.paths import REPO_ROOT, samples_dir
from service.cli import main
from tests.motion import variants as V

BVH = samples_dir() / "bvh"
CONTENT = BVH / "xia_neutral_16_000.bvh"


def run(*args, stdin: bytes | None = None):
    """The console command as a real process: stdin and stdout are the point of the test."""
    return subprocess.run(
        [sys.executable, "-m", "service.cli", *args],
        input=stdin, capture_output=True, cwd=REPO_ROOT, timeout=300,
    )  # fmt: skip


def run_main(capsys, *args) -> tuple[int, str, str]:
    """`stylize ARGS` in this process (exit code, stdout, stderr): the same `main` the console
    script calls, without a new interpreter's start-up."""
    try:
        code = main(list(args))
    except SystemExit as exc:  # argparse's own exits: --help, bad choices
        code = int(exc.code or 0)
    printed = capsys.readouterr()
    return code, printed.out, printed.err


def test_stdin_to_stdout():
    done = run("transfer", "--content", "-", "--style-name", "proud", "-o", "-",
               stdin=CONTENT.read_bytes())  # fmt: skip
    assert done.returncode == 0, done.stderr.decode()[-2000:]
    out = bvh.loads(done.stdout)
    assert out.skeleton.names == bvh.load(CONTENT).skeleton.names
    assert out.num_frames == bvh.load(CONTENT).num_frames
    assert b"wrote -" in done.stderr  # the message goes to stderr, the file to stdout


def test_batch_folder_with_a_summary_and_a_failure(tmp_path, capsys):
    src = tmp_path / "in"
    src.mkdir()
    for path in sorted(BVH.glob("xia_*.bvh")):
        (src / path.name).write_bytes(path.read_bytes())
    (src / "zup.bvh").write_text(bvh.dumps(V.turned(bvh.load(CONTENT), V.TURNS["Z"])))
    (src / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n")
    code = main(["transfer", "--content", str(src), "--style-name", "sad",
                 "-o", str(tmp_path / "out"), "--format", "glb"])  # fmt: skip
    printed = capsys.readouterr()
    assert code == 1  # one file failed: documented exit code 1
    assert "4 of 5 files done" in printed.err
    table = printed.out.splitlines()
    assert table[0].split()[:4] == ["file", "result", "frames", "up"]
    rows = {line.split()[0]: line.split() for line in table[1:]}
    assert rows["broken.bvh"][1] == "failed" and rows["zup.bvh"][1:4] == ["ok", "150", "Z"]
    written = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert written == [
        "xia_angry_13_000.glb", "xia_neutral_16_000.glb", "xia_old_13_000.glb", "zup.glb"
    ]  # fmt: skip
    names, positions = gltf.joint_positions(G.GLTF2().load(str(tmp_path / "out" / "zup.glb")))
    assert positions.shape[:2] == (150, 31)
    # A glob works the same (quoted, so the shell leaves it alone).
    assert main(["transfer", "--content", str(src / "xia_[an]*.bvh"), "--style-name", "sad",
                 "-o", str(tmp_path / "out2")]) == 0  # fmt: skip
    assert sorted(p.name for p in (tmp_path / "out2").glob("*.bvh")) == [
        "xia_angry_13_000.bvh", "xia_neutral_16_000.bvh"
    ]  # fmt: skip


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--strength", "2.5"], "strength"),
        (["--keep-posture", "-1"], "keep_posture"),
        (["--start", "2", "--end", "1"], "end must be after start"),
        (["--up", "w"], "invalid choice"),
    ],
)
def test_bad_options_exit_2(tmp_path, capsys, flags, message):
    code, _, err = run_main(capsys, "transfer", "--content", str(CONTENT), "--style-name",
                            "proud", "-o", str(tmp_path / "o.bvh"), *flags)  # fmt: skip
    assert code == 2 and message in err
    assert not (tmp_path / "o.bvh").exists()


def test_name_map_file_and_glb_by_suffix(tmp_path, capsys):
    import json

    from motion.rigs.registry import RIGS

    content = bvh.load(CONTENT)
    names = {n: f"j{i:02d}" for i, n in enumerate(content.skeleton.names)}
    renamed = tmp_path / "renamed.bvh"
    renamed.write_text(bvh.dumps(V.renamed(content, names)))
    cmu = next(spec for spec in RIGS if spec.name == "cmu").name_map
    (tmp_path / "map.json").write_text(json.dumps({c: names[j] for c, j in cmu.items()}))
    out = tmp_path / "out.glb"
    args = ["transfer", "--content", str(renamed), "--style-name", "proud", "-o", str(out)]
    assert run_main(capsys, *args)[0] == 2  # not recognised without the map
    exit_code, _, err = run_main(capsys, *args, "--name-map", str(tmp_path / "map.json"))
    assert exit_code == 0, err[-2000:]
    got, _ = gltf.joint_positions(G.GLTF2().load(str(out)))
    assert got == list(names.values())
    code = tmp_path / "code.json"
    assert run_main(capsys, "style-code", "--bvh", str(renamed), "-o", str(code),
                    "--name-map", str(tmp_path / "map.json"))[0] == 0  # fmt: skip
    assert len(json.loads(code.read_text())["code"]) == 144


def test_help_documents_exit_codes_and_defaults(capsys):
    code, text, _ = run_main(capsys, "transfer", "--help")
    assert code == 0
    assert "exit codes:" in text and "keeps the content's duration" in text
    assert "--name-map" in text and "--up" in text and "--in-place" in text
    assert "--keep-posture" in text

"""sha256 of what the CLI and the service answer on the sample inputs (data/samples/), to
prove a refactor changed no behaviour: run it before and after, then compare the two JSON
files.

    .venv/bin/python scripts/golden_outputs.py OUT.json [--keep DIR]
    .venv/bin/python scripts/golden_outputs.py --compare BEFORE.json AFTER.json

Only the public surfaces are used (the `stylize` command, service.app.create_app), so the
script runs unchanged on either side of a reorganisation. Fields that differ on every run
are normalised before hashing, and only those: timings (the CLI's "N ms", info's
timings_ms, Server-Timing), stored records' `created` times and the temporary folders.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import re
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "data" / "samples"  # motion.paths.samples_dir()
NEUTRAL = SAMPLES / "bvh" / "xia_neutral_16_000.bvh"
ANGRY = SAMPLES / "bvh" / "xia_angry_13_000.bvh"
OLD = SAMPLES / "bvh" / "xia_old_13_000.bvh"
VIDEO = SAMPLES / "video" / "27_Tennage_Hooligan.mp4"
OPENPOSE = SAMPLES / "openpose" / "27"
STYLIZE = [sys.executable, "-c", "import sys; from service.cli import main; sys.exit(main())"]


def sha(data: bytes | str) -> str:
    if isinstance(data, str):
        data = data.encode()
    return hashlib.sha256(data).hexdigest()


def normalise_json(value):
    if isinstance(value, dict):
        return {
            k: (
                "<t>"
                if k in ("created", "timings_ms", "finished", "expires")
                else normalise_json(v)
            )
            for k, v in value.items()
        }
    if isinstance(value, list):
        return [normalise_json(v) for v in value]
    return value


def normalise_text(text: str, tmp: Path) -> str:
    text = text.replace(str(tmp), "<tmp>")
    return re.sub(r"\d+ ms\)", "<t> ms)", text)


class Recorder:
    def __init__(self, keep: Path | None):
        self.hashes: dict[str, str] = {}
        self.keep = keep

    def add(self, name: str, data: bytes | str) -> None:
        self.hashes[name] = sha(data)
        if self.keep:
            (self.keep / name.replace("/", "_")).write_bytes(
                data.encode() if isinstance(data, str) else data
            )


def run_cli(rec: Recorder, name: str, args: list[str], tmp: Path, outputs=()) -> None:
    proc = subprocess.run([*STYLIZE, *map(str, args)], cwd=ROOT, capture_output=True, text=True)
    rec.add(f"cli/{name}/exit", str(proc.returncode))
    rec.add(f"cli/{name}/stdout", normalise_text(proc.stdout, tmp))
    rec.add(f"cli/{name}/stderr", normalise_text(proc.stderr, tmp))
    for out in outputs:
        path = tmp / out
        if not path.exists():
            rec.add(f"cli/{name}/{out}", "<missing>")
        elif out.endswith(".json"):
            doc = normalise_json(json.loads(path.read_text()))
            rec.add(f"cli/{name}/{out}", normalise_text(json.dumps(doc, sort_keys=True), tmp))
        else:
            rec.add(f"cli/{name}/{out}", path.read_bytes())


def cli_outputs(rec: Recorder, tmp: Path) -> None:
    for bvh_file in (NEUTRAL, ANGRY, OLD):
        run_cli(rec, f"bvh-info-{bvh_file.stem}", ["bvh", "info", bvh_file], tmp)
    run_cli(rec, "bvh-info-not-bvh", ["bvh", "info", VIDEO], tmp)
    run_cli(
        rec,
        "bvh-retarget",
        ["bvh", "retarget", ANGRY, "--to", "canonical", "-o", tmp / "canon.bvh"],
        tmp,
        ["canon.bvh"],
    )
    run_cli(rec, "pose2d-video", ["pose2d", VIDEO, "-o", tmp / "tracks.json"], tmp, ["tracks.json"])
    run_cli(
        rec,
        "pose2d-openpose",
        ["pose2d", "--keypoints", OPENPOSE, "-o", tmp / "op.json"],
        tmp,
        ["op.json"],
    )
    run_cli(
        rec,
        "style-code-bvh",
        ["style-code", "--bvh", ANGRY, "-o", tmp / "sc_bvh.json"],
        tmp,
        ["sc_bvh.json"],
    )
    run_cli(
        rec,
        "style-code-video",
        ["style-code", "--video", VIDEO, "-o", tmp / "sc_video.json"],
        tmp,
        ["sc_video.json"],
    )
    run_cli(
        rec,
        "style-code-tracks",
        ["style-code", "--tracks", OPENPOSE, "-o", tmp / "sc_tracks.json"],
        tmp,
        ["sc_tracks.json"],
    )
    for name, style in (
        ("video", ["--video", VIDEO]),
        ("tracks", ["--tracks", OPENPOSE]),
        ("bvh", ["--style", ANGRY]),
        ("name", ["--style-name", "proud"]),
        ("mix", ["--style-name", "proud+sad"]),
    ):
        run_cli(
            rec,
            f"transfer-{name}",
            [
                "transfer",
                "--content",
                NEUTRAL,
                *style,
                "-o",
                tmp / f"t_{name}.bvh",
                "--info",
                tmp / f"t_{name}.json",
            ],
            tmp,
            [f"t_{name}.bvh", f"t_{name}.json"],
        )
    run_cli(
        rec,
        "transfer-options",
        [
            "transfer",
            "--content",
            OLD,
            "--style-name",
            "sad",
            "--strength",
            "0.5",
            "--no-foot-fix",
            "--no-velocity-warp",
            "-o",
            tmp / "t_opt.bvh",
        ],
        tmp,
        ["t_opt.bvh"],
    )
    run_cli(
        rec,
        "transfer-unknown-style",
        ["transfer", "--content", NEUTRAL, "--style-name", "nope", "-o", tmp / "t_bad.bvh"],
        tmp,
    )
    run_cli(
        rec,
        "transfer-bad-content",
        ["transfer", "--content", VIDEO, "--style-name", "proud", "-o", tmp / "t_bad.bvh"],
        tmp,
    )


def response_record(rec: Recorder, name: str, response) -> dict | None:
    rec.add(f"http/{name}/status", str(response.status_code))
    headers = {
        k: v
        for k, v in response.headers.items()
        if k.lower() not in ("server-timing", "content-length", "date")
    }
    rec.add(f"http/{name}/headers", json.dumps(headers, sort_keys=True))
    kind = response.headers.get("content-type", "")
    if "json" in kind:
        doc = response.json()
        rec.add(f"http/{name}/body", json.dumps(normalise_json(doc), sort_keys=True))
        return doc
    rec.add(f"http/{name}/body", response.content)
    return None


def service_outputs(rec: Recorder, tmp: Path) -> None:
    from fastapi.testclient import TestClient

    from service.app import create_app
    from service.settings import Settings

    neutral, angry = NEUTRAL.read_bytes(), ANGRY.read_bytes()
    video = VIDEO.read_bytes()
    archive = io.BytesIO()
    with zipfile.ZipFile(archive, "w") as z:
        for f in sorted(OPENPOSE.iterdir()):
            z.writestr(f.name, f.read_bytes())
    keypoints = archive.getvalue()
    settings = Settings(data_dir=tmp / "data", load_in_background=False)
    with TestClient(create_app(settings)) as client:

        def post(name, path, files=None, data=None):
            return response_record(rec, name, client.post(path, files=files, data=data))

        def get(name, path):
            return response_record(rec, name, client.get(path))

        get("styles", "/styles")
        get("style-code-library", "/style-code?style=proud")
        post(
            "transfer-video",
            "/transfer",
            files={"bvh": ("n.bvh", neutral), "video": ("v.mp4", video, "video/mp4")},
        )
        post(
            "transfer-style",
            "/transfer",
            files={"bvh": ("n.bvh", neutral)},
            data={"style": "proud", "strength": "0.7"},
        )
        post(
            "transfer-style-bvh",
            "/transfer",
            files={"bvh": ("n.bvh", neutral), "style_bvh": ("a.bvh", angry)},
        )
        post(
            "transfer-keypoints",
            "/transfer",
            files={"bvh": ("n.bvh", neutral), "keypoints": ("k.zip", keypoints)},
        )
        post(
            "transfer-mix",
            "/transfer",
            files={"bvh": ("n.bvh", neutral)},
            data={"mix": json.dumps({"proud": 0.7, "sad": 0.3}), "foot_fix": "false"},
        )
        code = post(
            "style-code-video", "/style-code", files={"video": ("v.mp4", video, "video/mp4")}
        )
        post("style-code-bvh", "/style-code", files={"style_bvh": ("a.bvh", angry)})
        post("style-code-keypoints", "/style-code", files={"keypoints": ("k.zip", keypoints)})
        get("style-code-stored", f"/style-code?id={code['id']}")
        post(
            "transfer-code-id",
            "/transfer",
            files={"bvh": ("n.bvh", neutral)},
            data={"style_code_id": code["id"], "velocity_warp": "false"},
        )
        motion = post("motion-upload", "/motions", files={"bvh": ("n.bvh", neutral)})
        if motion and "id" in motion:
            post(
                "transfer-motion-id", "/transfer", data={"motion_id": motion["id"], "style": "sad"}
            )
        # Error cases.
        post(
            "err-unknown-style",
            "/transfer",
            files={"bvh": ("n.bvh", neutral)},
            data={"style": "nope"},
        )
        post(
            "err-unknown-code",
            "/transfer",
            files={"bvh": ("n.bvh", neutral)},
            data={"style_code_id": "0" * 32},
        )
        post("err-unknown-motion", "/transfer", data={"motion_id": "0" * 32, "style": "sad"})
        post(
            "err-bad-bvh",
            "/transfer",
            files={"bvh": ("n.bvh", b"HIERARCHY\nROOT x\n")},
            data={"style": "sad"},
        )
        post(
            "err-bad-video",
            "/transfer",
            files={"bvh": ("n.bvh", neutral), "video": ("v.mp4", b"not a video", "video/mp4")},
        )
        post(
            "err-two-styles",
            "/transfer",
            files={"bvh": ("n.bvh", neutral)},
            data={"style": "sad", "style_code_id": "x"},
        )
        post("err-no-content", "/transfer", data={"style": "sad"})
        post("err-bad-mix", "/transfer", files={"bvh": ("n.bvh", neutral)}, data={"mix": "[1]"})
        post("err-style-code-none", "/style-code", data={"keypoints_fps": "30"})
        post("err-style-bvh-bad", "/style-code", files={"style_bvh": ("a.bvh", b"MOTION\n")})
        get("err-style-code-unknown", "/style-code?id=" + "0" * 32)
        get("err-style-code-unknown-style", "/style-code?style=nope")
        get("err-not-found", "/no/such/path")
        get("static-handover-note", "/static/API_NEEDS.md")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("output", nargs="?", type=Path)
    parser.add_argument("--keep", type=Path, help="also keep every normalised output here")
    parser.add_argument("--compare", nargs=2, type=Path, metavar=("BEFORE", "AFTER"))
    args = parser.parse_args()
    if args.compare:
        before, after = (json.loads(p.read_text()) for p in args.compare)
        differ = sorted(k for k in before.keys() | after.keys() if before.get(k) != after.get(k))
        for key in differ:
            print(f"DIFFERS: {key}")
        print(
            f"{len(before.keys() & after.keys()) - len(differ)} of "
            f"{len(before.keys() | after.keys())} outputs identical"
        )
        return 1 if differ else 0
    if args.keep:
        args.keep.mkdir(parents=True, exist_ok=True)
    rec = Recorder(args.keep)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cli_outputs(rec, tmp)
        service_outputs(rec, tmp)
    args.output.write_text(json.dumps(rec.hashes, indent=1, sort_keys=True) + "\n")
    print(f"{len(rec.hashes)} outputs hashed into {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

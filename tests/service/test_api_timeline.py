"""Style timelines and variations through POST /transfer, POST /jobs/transfer and the CLI,
on the bundled model and a real held-out walk (7.1 s)."""

import io
import json
import zipfile

import numpy as np
import pytest
from fastapi.testclient import TestClient

from motion import bvh
from service.app import create_app
from service.cli import main
from tests.service.test_api import assert_problem, make_settings, wait_for_job

TIMELINE = [{"start": 0, "style": "proud"}, {"start": 3.5, "style": "elderly", "blend": 0.5}]


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    app = create_app(make_settings(tmp_path_factory.mktemp("data")))
    with TestClient(app) as c:
        yield c


@pytest.fixture(scope="module")
def walk(held_out_walk):
    return bvh.dumps(held_out_walk).encode()


def post(client, walk, path="/transfer", **data):
    return client.post(path, files={"bvh": ("walk.bvh", walk)}, data=data)


def test_a_timeline_answers_a_bvh_that_changes_style(client, walk):
    r = post(client, walk, timeline=json.dumps(TIMELINE))
    assert r.status_code == 200, r.text
    assert r.headers["x-style-source"] == "timeline"
    out = bvh.loads(r.text)
    proud = bvh.loads(post(client, walk, style="proud").text)
    elderly = bvh.loads(post(client, walk, style="elderly").text)
    assert out.num_frames == proud.num_frames
    cut = int(3.5 * out.fps)
    early, late = slice(0, cut - 30), slice(cut + 30, None)

    def off(a, b, frames):
        return np.abs(a.rotations[frames] - b.rotations[frames]).mean()

    assert off(out, proud, early) < off(out, elderly, early)
    assert off(out, elderly, late) < off(out, proud, late)


def test_a_timeline_job_runs(client, walk):
    r = post(client, walk, "/jobs/transfer", timeline=json.dumps(TIMELINE))
    assert r.status_code == 202, r.text
    done = wait_for_job(client, r.json()["id"])
    assert done["state"] == "done", done
    assert bvh.loads(client.get(done["result"]).text).num_frames > 200


@pytest.mark.parametrize(
    ("timeline", "status", "words"),
    [
        ([{"start": 0, "style": "proud"}, {"start": 0.5, "style": "sad"}], 422, "segment 0"),
        ([{"start": 0, "style": "proud"}, {"start": 6.5, "style": "sad"}], 422, "segment 1"),
        ([{"start": 1, "style": "proud"}], 422, "first segment must start at 0"),
        ([{"start": 0, "style": "proud"}, {"start": 0, "style": "sad"}], 422, "must increase"),
        ([{"start": 0}], 422, "exactly one of style"),
        ([{"start": 0, "style": "proud", "mix": {"sad": 1}}], 422, "exactly one of style"),
        ([{"start": 0, "style": "proud", "speed": 2}], 422, "speed"),
        ("not json", 422, "not JSON"),
        ({"start": 0, "style": "proud"}, 422, "a JSON list of segments"),
        ([{"start": 0, "style": "nonexistent"}], 404, "no library style 'nonexistent'"),
        ([{"start": 0, "style_code_id": "0" * 32}], 404, "no stored style code"),
        ([{"start": 0, "mix": {"proud": 1, "nope": 1}}], 404, "mix names 'nope'"),
    ],
)
def test_bad_timelines_are_clear_problems(client, walk, timeline, status, words):
    text = timeline if isinstance(timeline, str) else json.dumps(timeline)
    doc = assert_problem(post(client, walk, timeline=text), status, "timeline")
    assert words in doc["detail"], doc["detail"]


def test_a_timeline_conflicts_with_another_style_and_with_velocity_warp(client, walk):
    assert_problem(post(client, walk, timeline=json.dumps(TIMELINE), style="sad"), 400, "style")
    assert_problem(
        post(client, walk, timeline=json.dumps(TIMELINE), velocity_warp="true"),
        422,
        "velocity_warp",
    )


def test_a_timeline_with_a_mix_and_a_stored_code(client, walk):
    code = client.post("/style-code", files={"style_bvh": ("walk.bvh", walk)}).json()["id"]
    timeline = [
        {"start": 0, "mix": {"proud": 0.5, "sad": 0.5}},
        {"start": 3, "style_code_id": code, "blend": 1.0},
    ]
    r = post(client, walk, timeline=json.dumps(timeline))
    assert r.status_code == 200, r.text


def test_variations_answer_a_zip_and_repeat_with_the_seed(client, walk):
    r = post(client, walk, style="elderly", variations="3", seed="5")
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "application/zip"
    assert r.headers["x-variations"] == "3" and r.headers["x-seed"] == "5"
    assert 'filename="stylized.zip"' in r.headers["content-disposition"]
    with zipfile.ZipFile(io.BytesIO(r.content)) as z:
        names = z.namelist()
        motions = [bvh.loads(z.read(n).decode()) for n in names]
    assert names == ["variation_01.bvh", "variation_02.bvh", "variation_03.bvh"]
    assert not np.allclose(motions[0].rotations, motions[1].rotations, atol=1e-3)
    assert post(client, walk, style="elderly", variations="3", seed="5").content == r.content
    assert post(client, walk, style="elderly", variations="3", seed="6").content != r.content
    # The spread alone (the content's timing for all, no noise): twice the spread, about
    # twice as different.
    same_time = {
        "style": "elderly",
        "variations": "3",
        "seed": "5",
        "variation_timing": "0",
        "variation_noise": "0",
    }
    near, far = (
        [bvh.loads(z.read(n).decode()) for n in names]
        for z in (
            zipfile.ZipFile(io.BytesIO(post(client, walk, **same_time, variation_spread=x).content))
            for x in ("1", "2")
        )
    )

    def spread(ms):
        return np.mean([np.abs(a.rotations - b.rotations).mean() for a in ms for b in ms])

    assert spread(far) > 1.5 * spread(near)
    assert spread(motions) > spread(near)  # their own timing: more different still
    glb = post(client, walk, style="elderly", variations="2", format="glb")
    with zipfile.ZipFile(io.BytesIO(glb.content)) as z:
        assert z.namelist() == ["variation_01.glb", "variation_02.glb"]
        assert z.read("variation_01.glb")[:4] == b"glTF"


def test_variation_jobs_keep_the_zip(client, walk):
    r = post(client, walk, "/jobs/transfer", style="sad", variations="2", seed="1")
    done = wait_for_job(client, r.json()["id"])
    assert done["state"] == "done", done
    result = client.get(done["result"])
    assert result.headers["content-type"] == "application/zip"
    assert result.content == post(client, walk, style="sad", variations="2", seed="1").content
    # the job keeps variation_timing too
    timing = {"style": "sad", "variations": "2", "seed": "1", "variation_timing": "0"}
    r = post(client, walk, "/jobs/transfer", **timing)
    done = wait_for_job(client, r.json()["id"])
    kept = client.get(done["result"]).content
    assert kept == post(client, walk, **timing).content and kept != result.content
    # and variation_noise
    noise = {"style": "sad", "variations": "2", "seed": "1", "variation_noise": "0"}
    r = post(client, walk, "/jobs/transfer", **noise)
    done = wait_for_job(client, r.json()["id"])
    kept = client.get(done["result"]).content
    assert kept == post(client, walk, **noise).content and kept != result.content


@pytest.mark.parametrize(
    ("data", "status", "field"),
    [
        ({"style": "sad", "variations": "0"}, 422, "variations"),
        ({"style": "sad", "variations": "33"}, 422, "variations"),
        ({"style": "sad", "variations": "2", "seed": "-1"}, 422, "seed"),
        ({"style": "sad", "seed": "3"}, 400, "seed"),
        ({"style": "sad", "variations": "2", "variation_spread": "2.5"}, 422, "variation_spread"),
        ({"style": "sad", "variation_spread": "1"}, 400, "variation_spread"),
        ({"style": "sad", "variations": "2", "variation_timing": "1.5"}, 422, "variation_timing"),
        ({"style": "sad", "variations": "2", "variation_timing": "-1"}, 422, "variation_timing"),
        ({"style": "sad", "variation_timing": "1"}, 400, "variation_timing"),
        ({"style": "sad", "extend": "20", "variation_timing": "2"}, 422, "variation_timing"),
        ({"style": "sad", "variations": "2", "variation_noise": "1.5"}, 422, "variation_noise"),
        ({"style": "sad", "variations": "2", "variation_noise": "-0.1"}, 422, "variation_noise"),
        ({"style": "sad", "variation_noise": "0.2"}, 400, "variation_noise"),
        ({"style": "sad", "extend": "20", "variation_noise": "nan"}, 422, "variation_noise"),
        ({"timeline": json.dumps(TIMELINE), "variations": "2"}, 400, "variations"),
    ],
)
def test_bad_variations_are_clear_problems(client, walk, data, status, field):
    assert_problem(post(client, walk, **data), status, field)


def test_the_cli_takes_a_timeline_and_writes_variations(tmp_path, walk):
    content, timeline = tmp_path / "walk.bvh", tmp_path / "timeline.json"
    content.write_bytes(walk)
    timeline.write_text(json.dumps(TIMELINE))
    out = tmp_path / "out.bvh"
    args = ["transfer", "--content", str(content), "-o", str(out)]
    assert main([*args, "--timeline", str(timeline)]) == 0
    assert bvh.load(out).num_frames == bvh.loads(walk.decode()).num_frames
    timeline.write_text(
        json.dumps([{"start": 0, "style": "proud"}, {"start": 6.5, "style": "sad"}])
    )
    assert main([*args, "--timeline", str(timeline)]) == 2

    folder = tmp_path / "variations"
    many = ["transfer", "--content", str(content), "--style-name", "sad", "-o", str(folder)]
    assert main([*many, "--variations", "2", "--seed", "9"]) == 0
    files = sorted(p.name for p in folder.iterdir())
    assert files == ["variation_01.bvh", "variation_02.bvh"]
    first = (folder / "variation_01.bvh").read_bytes()
    assert main([*many, "--variations", "2", "--seed", "9"]) == 0
    assert (folder / "variation_01.bvh").read_bytes() == first
    assert main([*many, "--variations", "40"]) == 2
    assert main([*many, "--variations", "2", "--seed", "9", "--variation-timing", "0"]) == 0
    assert (folder / "variation_01.bvh").read_bytes() != first
    assert main([*many, "--variations", "2", "--variation-timing", "3"]) == 2
    assert main([*args, "--style-name", "sad", "--variation-timing", "0"]) == 2
    assert main([*many, "--variations", "2", "--seed", "9", "--variation-noise", "0"]) == 0
    assert (folder / "variation_01.bvh").read_bytes() != first
    assert main([*many, "--variations", "2", "--variation-noise", "1.5"]) == 2
    assert main([*args, "--style-name", "sad", "--variation-noise", "0"]) == 2


@pytest.fixture(scope="module")
def spliced_tracks():
    """Keypoint tracks (POST /pose2d's JSON) of two held-out walks of different styles,
    spliced: happy for 7.1 s, then old."""
    from model.training.data import iter_archive
    from tests.conftest import BANDAI_1
    from tests.model.test_inference_video import render_tracks
    from tests.model.test_segments import FIRST, SECOND, splice

    found = {
        stem: bvh.loads(data)
        for stem, data, _ in iter_archive(BANDAI_1)
        if data is not None and stem in (FIRST, SECOND)
    }
    return render_tracks(splice(found[FIRST], found[SECOND]), 20.0).to_json().encode()


def test_style_code_segments_of_a_clip_whose_style_changes(client, spliced_tracks):
    r = client.post(
        "/style-code",
        files={"keypoints": ("tracks.json", spliced_tracks)},
        data={"segments": "true", "keypoints_fps": "20"},
    )
    assert r.status_code == 201, r.text
    doc = r.json()
    parts = doc["segments"]
    assert len(parts) >= 2 and parts[0]["start"] == 0
    assert min(abs(p["start"] - 7.1) for p in parts[1:]) < 0.5
    for p in parts:
        stored = client.get("/style-code", params={"id": p["id"]}).json()
        assert stored["source"] == "keypoints-segment" and stored["facts"]["of"] == doc["id"]
        assert p["nearest_styles"] and p["end"] > p["start"]
    plain = client.post("/style-code", files={"keypoints": ("tracks.json", spliced_tracks)})
    assert "segments" not in plain.json()


def test_transfer_with_timeline_auto_follows_the_clips_stretches(client, walk, spliced_tracks):
    r = client.post(
        "/transfer",
        files={"bvh": ("walk.bvh", walk), "keypoints": ("tracks.json", spliced_tracks)},
        data={"timeline": "auto", "keypoints_fps": "20"},
    )
    assert r.status_code == 200, r.text
    used = json.loads(r.headers["x-timeline"])
    assert len(used) >= 2 and used[0]["start"] == 0
    assert r.headers["x-style-source"] == "timeline"
    # the same timeline, given explicitly, gives the same motion
    again = post(client, walk, timeline=json.dumps(used))
    assert again.status_code == 200 and again.text == r.text


def test_timeline_auto_and_segments_need_a_video_or_keypoints(client, walk):
    assert_problem(post(client, walk, timeline="auto", style="proud"), 400, "timeline")
    assert_problem(post(client, walk, timeline="auto"), 400, "timeline")
    r = client.post(
        "/style-code", files={"style_bvh": ("walk.bvh", walk)}, data={"segments": "true"}
    )
    assert_problem(r, 400, "segments")


@pytest.mark.slow
@pytest.mark.video
def test_segments_of_the_sample_video_and_its_slowed_copy(client, tmp_path):
    """The test clip from the samples: the sample video, then a copy of it at half speed
    (each frame twice), made here. The bundled 2D encoder does not tell the slowed walk from
    the walk (docs/timeline-variations.md); the answer's stretches still cover the clip
    without gaps, each with its own stored code."""
    import cv2

    from tests.conftest import SAMPLE_VIDEO, data_path

    capture = cv2.VideoCapture(str(data_path(SAMPLE_VIDEO)))
    fps, frames = capture.get(cv2.CAP_PROP_FPS), []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(cv2.resize(frame, (360, 360)))
    path = tmp_path / "spliced.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (360, 360))
    for frame in frames + [f for f in frames for _ in range(2)]:
        writer.write(frame)
    writer.release()
    r = client.post(
        "/style-code", files={"video": ("spliced.mp4", path.read_bytes())}, data={"segments": "1"}
    )
    assert r.status_code == 201, r.text
    parts = r.json()["segments"]
    seconds = 3 * len(frames) / fps
    assert parts[0]["start"] == 0 and parts[-1]["end"] == pytest.approx(seconds, abs=0.2)
    assert all(a["end"] == b["start"] for a, b in zip(parts[:-1], parts[1:], strict=True))
    assert len({p["id"] for p in parts}) == len(parts)


def test_extend_prolongs_a_walk(client, walk):
    r = post(client, walk, style="elderly", extend="15", seed="3")
    assert r.status_code == 200, r.text
    out = bvh.loads(r.text)
    assert out.num_frames == round(15 * out.fps) == int(r.headers["x-frames"])
    assert post(client, walk, style="elderly", extend="15", seed="3").text == r.text
    # at the content's own pace: the same length, another performance
    steady = post(client, walk, style="elderly", extend="15", seed="3", variation_timing="0")
    assert steady.status_code == 200, steady.text
    assert bvh.loads(steady.text).num_frames == out.num_frames and steady.text != r.text
    job = post(client, walk, "/jobs/transfer", style="elderly", extend="15", seed="3")
    done = wait_for_job(client, job.json()["id"])
    assert client.get(done["result"]).text == r.text
    # without the content noise: every repeat of the loop performed alike, other bytes
    alike = post(client, walk, style="elderly", extend="15", seed="3", variation_noise="0")
    assert alike.status_code == 200, alike.text
    assert bvh.loads(alike.text).num_frames == out.num_frames and alike.text != r.text


@pytest.mark.parametrize(
    ("data", "status", "field"),
    [
        ({"style": "sad", "extend": "3"}, 422, "extend"),  # not longer than the 7.1 s walk
        ({"style": "sad", "extend": "400"}, 422, "extend"),
        ({"style": "sad", "extend": "20", "variations": "2"}, 400, "extend"),
        ({"timeline": json.dumps(TIMELINE), "extend": "20"}, 400, "extend"),
    ],
)
def test_bad_extends_are_clear_problems(client, walk, data, status, field):
    assert_problem(post(client, walk, **data), status, field)


def test_the_cli_extends(tmp_path, walk):
    content, out = tmp_path / "walk.bvh", tmp_path / "long.bvh"
    content.write_bytes(walk)
    args = ["transfer", "--content", str(content), "--style-name", "proud", "-o", str(out)]
    assert main([*args, "--extend", "12", "--seed", "1"]) == 0
    assert bvh.load(out).num_frames == 360
    assert main([*args, "--extend", "2"]) == 2
    assert main([*args, "--extend", "12", "--seed", "1", "--variation-noise", "0"]) == 0
    assert main([*args, "--extend", "12", "--seed", "-1"]) == 2
    assert main([*args, "--extend", "12", "--seed", str(2**32)]) == 2
    # a batch (a folder) takes no variation options: refused, not ignored
    batch = ["transfer", "--content", str(tmp_path), "--style-name", "proud", "-o", str(out)]
    assert main([*batch, "--variation-noise", "0.1"]) == 2

"""The web page (service/static/) in a real headless Chromium against the real service.

Starts `stylize serve` as a process on a free loopback port with a fresh data dir, opens the
page, uploads the sample video and a sample BVH, waits for the transfer job, and checks the
keypoint overlay, the animated previews, the download, error messages and the phone layout.
Screenshots go to pytest's tmp dir; STYLIZE_WEB_SCREENSHOT=PATH also saves the desktop one
there, taken after the transfer of the sample video and before the webcam step
(docs/web-screenshot.png was made so).
"""

import os
import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import cv2
import httpx
import numpy as np
import pygltflib
import pytest
from playwright.sync_api import Page, expect, sync_playwright

from motion import bvh, gltf
from motion.paths import samples_dir

pytestmark = [pytest.mark.browser, pytest.mark.video, pytest.mark.slow]

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    # A fake webcam (a test pattern) and no permission prompt, for the recording test.
    "--use-fake-device-for-media-stream",
    "--use-fake-ui-for-media-stream",
]
VIDEO = samples_dir() / "video" / "27_Tennage_Hooligan.mp4"
CONTENT_BVH = samples_dir() / "bvh" / "xia_neutral_16_000.bvh"
STORED_BVH = samples_dir() / "bvh" / "xia_angry_13_000.bvh"
READY_TIMEOUT_S = 180
JOB_TIMEOUT_MS = 300_000


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def service_url(tmp_path_factory):
    """The real service, as users start it: `stylize serve` on a free loopback port."""
    data_dir = tmp_path_factory.mktemp("web-data")
    port = free_port()
    log_path = data_dir.parent / "serve.log"
    stylize = shutil.which("stylize", path=str(Path(sys.executable).parent)) or "stylize"
    with open(log_path, "wb") as log:
        process = subprocess.Popen(
            [
                stylize,
                "serve",
                "--host",
                "127.0.0.1",
                "--port",
                str(port),
                "--data-dir",
                str(data_dir),
            ],
            stdout=log,
            stderr=subprocess.STDOUT,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
    url = f"http://127.0.0.1:{port}/"
    try:
        deadline = time.monotonic() + READY_TIMEOUT_S
        while True:
            if process.poll() is not None:
                pytest.fail(f"stylize serve exited: {log_path.read_text()[-3000:]}")
            try:
                ready = httpx.get(url + "readyz", timeout=2)
                if ready.status_code == 200:
                    break
                if "failed to load" in ready.text:
                    pytest.fail(f"the service cannot load its models: {ready.text}")
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                log_tail = log_path.read_text()[-3000:]
                pytest.fail(f"service not ready in {READY_TIMEOUT_S} s: {log_tail}")
            time.sleep(0.5)
        yield url
    finally:
        process.terminate()
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@pytest.fixture(scope="module")
def browser():
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield browser
        browser.close()


def canvas_digest(page: Page, selector: str) -> tuple[str, int]:
    """A hash of the canvas's pixels and how many are in colour (bones, keypoints: not the
    grey grid, text or background)."""
    digest, inked = page.evaluate(
        """(selector) => {
            const canvas = document.querySelector(selector);
            const ctx = canvas.getContext("2d");
            const pixels = ctx.getImageData(0, 0, canvas.width, canvas.height).data;
            let inked = 0, hash = 0;
            for (let i = 0; i < pixels.length; i += 4) {
                const r = pixels[i], g = pixels[i + 1], b = pixels[i + 2];
                if (pixels[i + 3] > 128 && Math.max(r, g, b) - Math.min(r, g, b) > 80) inked++;
                const value = pixels[i] + 7 * pixels[i + 1] + 13 * pixels[i + 2] + pixels[i + 3];
                hash = (hash * 31 + value) | 0;
            }
            return [String(hash), inked];
        }""",
        selector,
    )
    return digest, inked


def wait_for_ink(page: Page, selector: str, minimum: int, timeout_s: float = 10) -> None:
    """Wait until the canvas has drawn something (drawing happens on the next animation frame)."""
    deadline = time.monotonic() + timeout_s
    while (inked := canvas_digest(page, selector)[1]) < minimum:
        assert time.monotonic() < deadline, f"{selector} draws nothing ({inked} pixels)"
        page.wait_for_timeout(50)


def write_blank_video(path: Path) -> None:
    """A second of an empty grey room: a real video with nobody in it."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 24, (160, 120))
    for i in range(24):
        writer.write(np.full((120, 160, 3), 90 + i, np.uint8))
    writer.release()
    assert path.stat().st_size > 0


def joint_names(text: str) -> list[str]:
    return list(bvh.loads(text).skeleton.names)


def bvh_frames(text: str) -> int:
    return bvh.loads(text).num_frames


def exercise_page(browser, url: str, out_dir: Path, screenshot: Path | None = None) -> None:
    """The whole user journey; also used by hand against a development server."""
    context = browser.new_context(viewport={"width": 1280, "height": 1000}, accept_downloads=True)
    page = context.new_page()
    console_errors = []
    page.on("pageerror", lambda exc: console_errors.append(str(exc)))
    page.goto(url)
    expect(page.locator("h1")).to_have_text("Stylize")

    # Inputs: the content BVH previews at once, the video gets its 2D keypoints.
    page.set_input_files("#bvh", str(CONTENT_BVH))
    expect(page.locator("#content-info")).to_contain_text("frames")
    page.set_input_files("#video", str(VIDEO))
    keypoint_status = page.locator("#keypoint-status")
    expect(keypoint_status).to_have_attribute("data-state", "done", timeout=120_000)
    wait_for_ink(page, "#keypoints", 50)
    # The style clip's timeline spans the video; use it from 0 to 3 s.
    expect(page.locator("#style-timeline")).to_be_visible()
    assert float(page.locator("#style_end").get_attribute("max")) > 3
    page.locator("#style_end").fill("3")

    # The transfer job, with visible progress.
    page.click("#start")
    expect(page.locator("#status")).to_have_attribute("data-state", "running")
    expect(page.locator("#progress")).to_be_visible()
    expect(page.locator("#status")).to_have_attribute("data-state", "done", timeout=JOB_TIMEOUT_MS)
    expect(page.locator("#result-info")).to_contain_text("frames")
    assert not page.locator(".error:not(:empty)").count(), page.locator(".error").all_inner_texts()
    # What was used: the content's frames (all: durations are kept), the style clip's
    # frames (within 0 to 3 s of the video) and how sure the style code is.
    facts = page.locator("#result-facts").inner_text()
    frames = bvh_frames(CONTENT_BVH.read_text())
    assert f"content frames 0-{frames}" in facts and f"{frames} frames out" in facts, facts
    style_frames = re.search(r"style video frames (\d+)-(\d+)", facts)
    assert style_frames and 60 <= int(style_frames[2]) - int(style_frames[1]) <= 100, facts
    assert 0.3 < float(re.search(r"style confidence (\d\.\d+)", facts)[1]) <= 1.0

    # Both previews animate while playing...
    wait_for_ink(page, "#content-canvas", 300)
    wait_for_ink(page, "#result-canvas", 300)
    content_a = canvas_digest(page, "#content-canvas")[0]
    result_a = canvas_digest(page, "#result-canvas")[0]
    page.wait_for_timeout(400)
    content_b, _ = canvas_digest(page, "#content-canvas")
    result_b, _ = canvas_digest(page, "#result-canvas")
    assert content_a != content_b, "the content preview does not change over time"
    assert result_a != result_b, "the result preview does not change over time"

    # ...stand still when paused, and follow the scrubber.
    page.click("#play")
    expect(page.locator("#play")).to_have_text("Play")
    scrub = page.locator("#scrub")
    last = int(scrub.get_attribute("max"))
    assert last > 10
    scrub.fill("0")
    page.wait_for_timeout(100)
    first_frame = canvas_digest(page, "#result-canvas")[0]
    page.wait_for_timeout(300)
    assert canvas_digest(page, "#result-canvas")[0] == first_frame, "paused, yet the view changes"
    scrub.fill(str(last // 2))
    page.wait_for_timeout(100)
    assert canvas_digest(page, "#result-canvas")[0] != first_frame, "scrubbing changes nothing"
    expect(page.locator("#time")).not_to_have_text("0.00 s")
    page.click("#play")

    # The download is a valid BVH in the content's rig.
    with page.expect_download() as download_info:
        page.click("#download")
    download = download_info.value
    assert download.suggested_filename.endswith(".bvh")
    saved = out_dir / download.suggested_filename
    download.save_as(saved)
    assert joint_names(saved.read_text()) == joint_names(CONTENT_BVH.read_text())
    # ...and so is the GLB: a glTF whose joints are the content's.
    with page.expect_download() as download_info:
        page.click("#download-glb")
    glb = out_dir / download_info.value.suggested_filename
    download_info.value.save_as(glb)
    assert glb.suffix == ".glb"
    names, positions = gltf.joint_positions(pygltflib.GLTF2().load(str(glb)))
    assert names == joint_names(CONTENT_BVH.read_text()) and len(positions) == frames

    # The screenshots show this transfer: the sample video with its keypoints beside the
    # content and its result (before the webcam step puts the fake camera's test pattern
    # into the video input).
    shown = page.evaluate("() => document.getElementById('video').files[0].name")
    assert shown == VIDEO.name, shown
    if screenshot is not None:
        page.screenshot(path=str(screenshot), full_page=True)
    page.screenshot(path=str(out_dir / "web-desktop.png"), full_page=True)

    # The webcam (Chromium's fake camera) records a clip into the video input.
    page.click("#record")
    expect(page.locator("#record")).to_have_text("Stop recording")
    page.wait_for_timeout(1500)
    page.click("#record")
    expect(page.locator("#record-status")).to_contain_text("Recorded")
    recorded = page.evaluate("() => document.getElementById('video').files[0]")
    chosen = page.evaluate(
        "() => [document.getElementById('video').files[0].name, "
        "document.getElementById('video').files[0].size]"
    )
    assert recorded is not None and chosen[0] == "webcam.webm" and chosen[1] > 1000

    # API errors appear next to the field they concern: a job that fails (no person in the
    # video) reports its problem at the video field...
    blank_video = out_dir / "no-person.mp4"
    write_blank_video(blank_video)
    page.set_input_files("#video", str(blank_video))
    expect(keypoint_status).to_have_attribute("data-state", "error", timeout=60_000)
    page.click("#start")
    expect(page.locator("#status")).to_have_attribute("data-state", "error", timeout=JOB_TIMEOUT_MS)
    expect(page.locator('.error[data-error-for="video"]')).to_contain_text("no person")
    # ...so does a BVH offered as the video...
    page.set_input_files("#video", str(CONTENT_BVH))
    video_error = page.locator('.error[data-error-for="video"]')
    expect(video_error).not_to_be_empty(timeout=60_000)
    assert len(video_error.inner_text()) > 10
    # ...and a library style that does not exist (the service's detail, shown on the page).
    page.check('input[name="style-kind"][value="library"]')
    expect(page.locator("#style")).to_be_visible()
    expect(page.locator("#video-drop")).to_be_hidden()
    page.evaluate("""() => {
        const select = document.getElementById("style");
        select.add(new Option("no-such-style", "no-such-style"));
        select.value = "no-such-style";
    }""")
    page.click("#start")
    expect(page.locator("#status")).to_have_attribute("data-state", "error", timeout=60_000)
    expect(page.locator('.error[data-error-for="style"]')).to_contain_text("no-such-style")
    # A file that is not BVH is refused by the page itself, next to its field.
    page.set_input_files("#bvh", str(VIDEO))
    expect(page.locator('.error[data-error-for="bvh"]')).to_contain_text("not a BVH")
    assert not console_errors, console_errors
    context.close()


def test_web_page_end_to_end(service_url, browser, tmp_path):
    exercise_page(browser, service_url, tmp_path, os.environ.get("STYLIZE_WEB_SCREENSHOT"))
    assert (tmp_path / "web-desktop.png").stat().st_size > 10_000


def test_web_page_stored_motion_library_style_and_phone_width(service_url, browser, tmp_path):
    stored = httpx.post(
        service_url + "motions",
        files={"bvh": (STORED_BVH.name, STORED_BVH.read_bytes(), "application/octet-stream")},
        timeout=60,
    )
    assert stored.status_code in (200, 201), stored.text
    motion_id = str(stored.json()["id"])

    context = browser.new_context(
        viewport={"width": 390, "height": 844},
        device_scale_factor=2,
        is_mobile=True,
        has_touch=True,
    )
    page = context.new_page()
    page.goto(service_url)
    # Pickers list the stored motion and the library styles.
    page.check('input[name="content-kind"][value="stored"]')
    expect(page.locator(f'#motion_id option[value="{motion_id}"]')).to_have_count(1)
    page.select_option("#motion_id", motion_id)
    stored_joints = len(joint_names(STORED_BVH.read_text()))
    expect(page.locator("#content-info")).to_contain_text(f"{stored_joints} joints")
    page.check('input[name="style-kind"][value="library"]')
    expect(page.locator("#style")).to_be_visible()
    assert page.locator("#style option").count() > 1, "no library styles listed"
    assert not page.locator('.error[data-error-for="style"]').inner_text()

    # Phone width: nothing wider than the screen, the two views stacked.
    width = page.evaluate("() => document.documentElement.scrollWidth")
    assert width <= 390, f"page is {width}px wide on a 390px screen"
    content_box = page.locator("#content-canvas").bounding_box()
    result_box = page.locator("#result-canvas").bounding_box()
    assert result_box["y"] >= content_box["y"] + content_box["height"] - 1
    assert content_box["width"] > 300
    wait_for_ink(page, "#content-canvas", 300)
    page.screenshot(path=str(tmp_path / "web-phone.png"), full_page=True)
    context.close()


def test_web_page_strength_slider_exaggerates_up_to_two(service_url, browser):
    """The strength slider runs 0-2 (docs/strength.md): set to 2 it labels 2.00, posts
    strength=2 and the job runs through."""
    context = browser.new_context()
    page = context.new_page()
    # the form the page sends (Chromium hands Playwright no multipart body with files in it)
    page.add_init_script(
        """const send = window.fetch;
        window.fetch = (url, init) => {
          const form = init && init.body instanceof FormData ? init.body : null;
          if (form) window.sentStrength = form.get("strength");
          return send(url, init);
        };"""
    )
    page.goto(service_url)
    slider = page.locator("#strength")
    assert slider.get_attribute("min") == "0" and slider.get_attribute("max") == "2"
    slider.fill("2")
    expect(page.locator("#strength-value")).to_have_text("2.00")
    page.set_input_files("#bvh", str(CONTENT_BVH))
    expect(page.locator("#content-info")).to_contain_text("frames")
    page.check('input[name="style-kind"][value="library"]')
    page.select_option("#style", "sad")
    page.click("#start")
    expect(page.locator("#status")).to_have_attribute("data-state", "done", timeout=JOB_TIMEOUT_MS)
    assert not page.locator(".error:not(:empty)").count(), page.locator(".error").all_inner_texts()
    assert page.evaluate("() => window.sentStrength") == "2"
    context.close()

"""The page's style timeline editor and variations, in headless Chromium against the real
service (`stylize serve`, tests/service/test_web.py's fixtures), on a held-out walk."""

import io
import zipfile

import pytest
from playwright.sync_api import expect

from motion import bvh
from tests.service.test_web import JOB_TIMEOUT_MS, browser, service_url, wait_for_ink

pytestmark = [pytest.mark.browser, pytest.mark.slow]
__all__ = ["browser", "service_url"]  # the fixtures, used by name


def test_timeline_editor_and_variations(service_url, browser, held_out_walk, tmp_path):
    content = tmp_path / "walk.bvh"
    content.write_text(bvh.dumps(held_out_walk))
    context = browser.new_context(viewport={"width": 1280, "height": 1000}, accept_downloads=True)
    page = context.new_page()
    console_errors = []
    page.on("pageerror", lambda exc: console_errors.append(str(exc)))
    page.goto(service_url)
    expect(page.locator("#style option")).not_to_have_count(1)  # the library has loaded
    page.set_input_files("#bvh", str(content))
    expect(page.locator("#content-info")).to_contain_text("frames")

    # Choosing "Timeline" offers a first segment at 0 and shows the bar under the preview.
    page.check('input[name="style-kind"][value="timeline"]')
    expect(page.locator("#timeline-rows .segment")).to_have_count(1)
    expect(page.locator("#timeline-bar")).to_be_visible()
    rows = page.locator("#timeline-rows .segment")
    rows.nth(0).locator(".seg-style").select_option("proud")
    # A segment shorter than a network window is refused on the page, next to the editor.
    page.click("#timeline-add")
    rows.nth(1).locator(".seg-start").fill("0.5")
    page.click("#start")
    expect(page.locator('.error[data-error-for="timeline"]')).to_contain_text("lasts 0.50 s")
    rows.nth(1).locator(".seg-start").fill("3.5")
    rows.nth(1).locator(".seg-style").select_option("exhausted")
    expect(page.locator("#timeline-bar .bar-segment")).to_have_count(2)
    bar = page.locator("#timeline-bar .bar-segment")
    expect(bar.nth(0)).to_have_text("proud")
    expect(bar.nth(1)).to_have_text("exhausted")
    # A click on the bar adds a segment there (at about 6 s of the 7.1 s walk); remove it.
    # (a locator's click scrolls the bar into view first; a mouse click at page coordinates
    # would miss it below the fold)
    box = page.locator("#timeline-bar").bounding_box()
    page.locator("#timeline-bar").click(position={"x": box["width"] * 0.85, "y": box["height"] / 2})
    expect(rows).to_have_count(3)
    assert 5.5 < float(rows.nth(2).locator(".seg-start").input_value()) < 6.5
    rows.nth(2).locator(".seg-remove").click()
    expect(rows).to_have_count(2)

    page.click("#start")
    expect(page.locator("#status")).to_have_attribute("data-state", "done", timeout=JOB_TIMEOUT_MS)
    assert not page.locator(".error:not(:empty)").count(), page.locator(".error").all_inner_texts()
    wait_for_ink(page, "#result-canvas", 300)

    # Variations: three, side by side, and the zip to download.
    page.fill("#variations", "3")
    page.fill("#seed", "4")
    page.check('input[name="style-kind"][value="library"]')
    page.locator("#style").select_option("elderly")
    page.click("#start")
    expect(page.locator("#status")).to_have_attribute("data-state", "done", timeout=JOB_TIMEOUT_MS)
    expect(page.locator("#status")).to_contain_text("3 variations")
    expect(page.locator("#variations-grid canvas")).to_have_count(3)
    for k in range(1, 4):  # small views of a long walk: a small figure
        wait_for_ink(page, f"#variations-grid figure:nth-child({k}) canvas", 40)
    expect(page.locator("#download")).to_have_text("Download ZIP")
    expect(page.locator("#download-glb")).to_be_hidden()
    first = downloaded_zip(page, tmp_path / "timed")
    assert list(first) == [f"variation_0{k}.bvh" for k in (1, 2, 3)]
    assert len(set(first.values())) == 3  # three performances
    # The same three at the content's own timing: other performances of the same seed.
    page.uncheck("#variation_timing")
    untimed = rerun_and_download(page, tmp_path / "untimed")
    assert list(untimed) == list(first)
    assert untimed["variation_01.bvh"] != first["variation_01.bvh"]
    # And without the content noise: every stride performed alike, other bytes again.
    page.uncheck("#variation_noise")
    plain = rerun_and_download(page, tmp_path / "plain")
    assert plain["variation_01.bvh"] not in (first["variation_01.bvh"], untimed["variation_01.bvh"])
    assert not console_errors, console_errors
    context.close()


def downloaded_zip(page, folder) -> dict[str, bytes]:
    """The result's zip, downloaded through the page's button: {file name: bytes}."""
    with page.expect_download() as download_info:
        page.click("#download")
    folder.mkdir()
    saved = folder / download_info.value.suggested_filename
    download_info.value.save_as(saved)
    with zipfile.ZipFile(io.BytesIO(saved.read_bytes())) as z:
        return {name: z.read(name) for name in z.namelist()}


def rerun_and_download(page, folder) -> dict[str, bytes]:
    page.click("#start")
    expect(page.locator("#status")).to_have_attribute("data-state", "done", timeout=JOB_TIMEOUT_MS)
    return downloaded_zip(page, folder)

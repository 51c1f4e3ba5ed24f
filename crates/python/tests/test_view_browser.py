"""cafm.view in a real browser: headless Chromium (Debian's chromium and chromium-driver,
driven by selenium) opens the grid of a fitted demo run and a row page, with WebGL through
SwiftShader. The grid names the rows, the row page draws the mesh (its canvas is not
blank), and the console has no error (favicon included). Skips where Chromium is missing,
fails then under CAFM_REQUIRE_DATA=1. CAFM_VIEW_SCREENSHOTS=DIR keeps screenshots."""

import json
import os
import pathlib
import shutil
import tempfile
import time
import urllib.parse
import urllib.request

import pytest

import cafm
from conftest import DEMO_LANDMARKS, DEMO_MODEL

# The flags this closed network needs (no background connections), WebGL in software.
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--window-size=1280,900"]


def browser_paths():
    """Chromium and ChromeDriver: CAFM_CHROMIUM / CAFM_CHROMEDRIVER or on PATH."""
    chromium = os.environ.get("CAFM_CHROMIUM") or shutil.which("chromium")
    driver = os.environ.get("CAFM_CHROMEDRIVER") or shutil.which("chromedriver")
    if not (chromium and driver):
        why = "no chromium and chromedriver (apt-get install chromium chromium-driver)"
        if os.environ.get("CAFM_REQUIRE_DATA") == "1":
            pytest.fail(f"{why}, and CAFM_REQUIRE_DATA=1 makes a skip a failure")
        pytest.skip(why)
    try:
        import selenium  # noqa: F401
    except ImportError:
        if os.environ.get("CAFM_REQUIRE_DATA") == "1":
            pytest.fail("selenium is not installed, and CAFM_REQUIRE_DATA=1")
        pytest.skip("selenium is not installed (pip install selenium)")
    return chromium, driver


@pytest.fixture(scope="module")
def browser():
    chromium, driver_path = browser_paths()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    profile = tempfile.mkdtemp(prefix="cafm-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    for f in FLAGS:
        opts.add_argument(f)
    opts.add_argument(f"--user-data-dir={profile}")
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(driver_path), options=opts)
    driver.set_page_load_timeout(60)
    yield driver
    driver.quit()
    shutil.rmtree(profile, ignore_errors=True)


def wait_ready(driver, timeout=60):
    end = time.time() + timeout
    while time.time() < end:
        state = driver.execute_script("return document.body && document.body.dataset.ready")
        if state:
            return state
        time.sleep(0.05)
    raise AssertionError(f"{driver.current_url}: the page never became ready")


def console_errors(driver):
    return [e for e in driver.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]


def screenshot(driver, name):
    folder = os.environ.get("CAFM_VIEW_SCREENSHOTS")
    if folder:
        pathlib.Path(folder).mkdir(parents=True, exist_ok=True)
        driver.save_screenshot(str(pathlib.Path(folder) / name))


# Pixels of the WebGL canvas that differ from its clear colour (#e9e9e4), and distinct
# colours among them: a drawn, shaded mesh has many of both.
CANVAS_PIXELS = """
const c = document.querySelector('#view3d canvas');
if (!c) return null;
const t = document.createElement('canvas');
t.width = c.width; t.height = c.height;
const g = t.getContext('2d');
g.drawImage(c, 0, 0);
const d = g.getImageData(0, 0, t.width, t.height).data;
let drawn = 0; const colours = new Set();
for (let i = 0; i < d.length; i += 4) {
  if (Math.abs(d[i] - 0xe9) + Math.abs(d[i + 1] - 0xe9) + Math.abs(d[i + 2] - 0xe4) > 12) {
    drawn++; colours.add((d[i] << 16) | (d[i + 1] << 8) | d[i + 2]);
  }
}
return {drawn: drawn, total: d.length / 4, colours: colours.size};
"""


def card_names(browser):
    """The names on the grid's cards, read in one script: the grid re-renders as it filters,
    so element handles found in one call may be gone by the next."""
    return browser.execute_script(
        "return [...document.querySelectorAll('.card .name')].map((e) => e.textContent.trim())")


def test_grid_and_row_page_in_chromium(browser, tmp_path):
    out = tmp_path / "run"
    cafm.fit_dataset(str(DEMO_MODEL), str(DEMO_LANDMARKS), str(out),
                     outputs="params,landmarks,uncertainty,meshes-glb,overlays")
    url = cafm.view(out)
    with urllib.request.urlopen(url + "api/rows?limit=1000&sort=rmse") as r:
        rows = json.loads(r.read())["rows"]
    images = [r["image"] for r in rows]

    browser.get(url)
    assert wait_ready(browser) == "true"
    # Every card of the first screen shows its decoded thumbnail. Cards, images and their
    # state are read in one script: the virtual grid may rebuild its cards (new <img>
    # elements, not yet loaded) between two calls.
    state = "const c = [...document.querySelectorAll('.card')]; return {" \
        "names: c.map((e) => e.querySelector('.name').textContent.trim()), " \
        "loaded: c.filter((e) => { const i = e.querySelector('img'); " \
        "return i && i.complete && i.naturalWidth > 0; }).length};"
    end = time.time() + 90
    while True:
        seen = browser.execute_script(state)
        if (seen["names"] and seen["loaded"] == len(seen["names"])) or time.time() > end:
            break
        time.sleep(0.05)
    names = seen["names"]
    assert names, "the grid shows cards"
    assert names == images[:len(names)], "the grid names the rows, in RMSE order"
    assert len(names) < len(images) or len(images) <= 40, "only the cards in view exist"
    # Every card shows its thumbnail. (Until the server moved off tiny_http 0.12, about one
    # run in three left one unloaded: its pool lost a connection opened in a burst.)
    assert seen["loaded"] == len(names), (seen["loaded"], len(names), console_errors(browser))
    screenshot(browser, "index.png")
    assert console_errors(browser) == []

    # Search narrows the grid to one name.
    box = browser.find_element("id", "search")
    box.send_keys(images[3])
    end = time.time() + 20
    while time.time() < end:
        shown = card_names(browser)
        if shown == [images[3]]:
            break
        time.sleep(0.05)
    assert shown == [images[3]]

    worst = images[-1]
    browser.get(url + "row/" + urllib.parse.quote(worst, safe="") + "?sort=rmse")
    assert wait_ready(browser) == "true"
    assert browser.execute_script("return document.body.dataset.mesh") == "drawn"
    assert browser.find_element("id", "title").text == worst
    pixels = browser.execute_script(CANVAS_PIXELS)
    assert pixels and pixels["drawn"] > 0.05 * pixels["total"], pixels
    assert pixels["colours"] > 50, pixels
    prev = browser.find_element("id", "prev").get_attribute("href")
    assert prev.endswith("/row/" + urllib.parse.quote(images[-2], safe="") + "?sort=rmse")
    assert browser.find_element("id", "next").get_attribute("aria-disabled") == "true"
    assert "landmark" in browser.find_element("id", "landmarks").text
    screenshot(browser, "row.png")
    assert console_errors(browser) == []

"""The HTML player in a real browser: Debian's headless Chromium driven by Selenium.

Needs ``chromium`` and ``chromedriver`` on PATH (``apt-get install chromium
chromium-driver``) and the ``selenium`` package (the ``dev`` extra); skipped otherwise.
Selenium gets the driver's path explicitly, so it never tries to download a browser
or a driver.
"""

from __future__ import annotations

import io
import shutil

import numpy as np
import pytest

import newtonform as nf
from newtonform.animation import save_animation

pytestmark = pytest.mark.browser

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
N_FRAMES = 8


@pytest.fixture
def browser(tmp_path):
    if not (CHROMIUM and CHROMEDRIVER):
        pytest.skip("needs Debian's chromium and chromium-driver (apt-get install chromium chromium-driver)")
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--no-first-run",
        "--disable-sync",
        "--window-size=900,900",
        f"--user-data-dir={tmp_path / 'profile'}",
    ):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    try:
        yield driver
    finally:
        driver.quit()


def _png(data: bytes) -> np.ndarray:
    from PIL import Image

    with Image.open(io.BytesIO(data)) as im:
        return np.asarray(im.convert("RGB"), dtype=np.int16)


def test_html_player_in_headless_chromium(browser, tmp_path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    f = nf.get_formation("paper-triangle")
    traj = nf.simulate(f, nf.random_initial_positions(f, rng=0), n_steps=80, step_size=0.05)
    page = save_animation(traj, tmp_path / "player.html", max_frames=N_FRAMES, dpi=60)

    browser.get(page.resolve().as_uri())
    slider = browser.find_element(By.CSS_SELECTOR, "input.anim-slider")
    # the player is built in a setTimeout after load; it then sets the slider's range
    WebDriverWait(browser, 20).until(lambda d: slider.get_attribute("max") == str(N_FRAMES - 1))
    img = browser.find_element(By.CSS_SELECTOR, "div.animation img")
    WebDriverWait(browser, 20).until(lambda d: d.execute_script("return arguments[0].naturalWidth", img) > 0)
    assert browser.execute_script("return document.readyState") == "complete"
    first = img.screenshot_as_png
    sources = [img.get_attribute("src")]

    nxt = browser.find_element(By.CSS_SELECTOR, "button[title='Next frame']")
    for k in range(1, N_FRAMES):
        nxt.click()
        assert slider.get_attribute("value") == str(k)
        sources.append(img.get_attribute("src"))
    nxt.click()  # at the end: stays on the last frame
    assert slider.get_attribute("value") == str(N_FRAMES - 1)
    assert len(set(sources)) == N_FRAMES  # every click showed a new frame
    assert all(s.startswith("data:image/png;base64,") for s in sources)
    last = img.screenshot_as_png

    a, b = _png(first), _png(last)
    assert a.shape == b.shape
    assert np.mean(np.any(a != b, axis=2)) > 0.01  # the robots moved: > 1 % of the pixels differ

    # driving the slider back to 0 shows the first frame again, pixel for pixel
    browser.execute_script("arguments[0].value = 0; arguments[0].dispatchEvent(new Event('input'));", slider)
    assert img.get_attribute("src") == sources[0]
    assert np.array_equal(_png(img.screenshot_as_png), a)

    resources = browser.execute_script("return performance.getEntriesByType('resource').map(e => e.name)")
    assert [r for r in resources if not r.startswith("data:")] == []  # no network request
    errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
    assert errors == []

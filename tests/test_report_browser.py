"""The report in a real browser: the system's headless Chromium, driven by selenium through the
system's chromedriver (no browser is downloaded), with networking off. The page loads without
a console error, its 3-D view is drawn and changes as the slider moves, the play button moves
the cursor, and the slider's last step shows the arm at t_f. A screenshot is left in target/.

The browser runs in a process group of its own and is killed on every path: after the test, on
an error, and by a watchdog when the session outlives ``DEADLINE``. ``FBSWARM_REQUIRE_BROWSER=1``
(``.ci/run`` sets it) turns a missing browser into a failure instead of a skip."""

import contextlib
import io
import os
import shutil
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow

pytest.importorskip("plotly")
pytest.importorskip("selenium")

import fbswarm as fb  # noqa: E402
from fbswarm import report as rp  # noqa: E402

#: Seconds a browser session may last on a loaded 2-core machine before the watchdog kills it.
DEADLINE = 300
#: Seconds to wait for one thing in the page (the page itself, a frame drawn).
WAIT = 120
#: Steps of the report's slider here.
STEPS = 12
SHOT = Path(__file__).resolve().parents[1] / "target" / "report-chromium.png"


def _programs() -> tuple[str, str] | None:
    browser = next((p for p in ("/usr/lib/chromium/chromium", shutil.which("chromium"),
                                shutil.which("chromium-browser")) if p and os.access(p, os.X_OK)), None)
    driver = shutil.which("chromedriver") or ("/usr/bin/chromedriver" if os.access("/usr/bin/chromedriver", os.X_OK)
                                              else None)
    return (browser, driver) if browser and driver else None


def _kill_group(pid: int | None) -> None:
    if pid is None:
        return
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pid, signal.SIGKILL)


@contextlib.contextmanager
def chromium(tmp_path: Path):
    """A headless Chromium session (selenium), killed with all its processes at the end."""
    found = _programs()
    if found is None:
        message = "no chromium and chromedriver here (apt-get install chromium chromium-driver)"
        if os.environ.get("FBSWARM_REQUIRE_BROWSER"):
            pytest.fail(message)
        pytest.skip(message)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    browser, driver_path = found
    opts = webdriver.ChromeOptions()
    opts.binary_location = browser
    for arg in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--disable-gpu-sandbox",
                "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--window-size=1400,1100",
                f"--user-data-dir={tmp_path / 'profile'}", "--no-first-run", "--no-default-browser-check",
                "--disable-extensions", "--disable-background-networking", "--disable-component-update",
                "--disable-sync", "--metrics-recording-only", "--mute-audio",
                # No network at all: every host is unknown and every proxy is closed.
                "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE localhost", "--proxy-server=127.0.0.1:9",
                "--proxy-bypass-list=<-loopback>"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    service = Service(driver_path, popen_kw={"start_new_session": True},
                      log_output=str(tmp_path / "chromedriver.log"))

    def group() -> int | None:
        """chromedriver's process group (its own session), the browser's processes in it."""
        process = getattr(service, "process", None)
        return None if process is None else process.pid

    timer = threading.Timer(DEADLINE, lambda: _kill_group(group()))
    timer.daemon = True
    timer.start()
    driver = None
    try:
        driver = webdriver.Chrome(service=service, options=opts)
        driver.process_group = group()
        yield driver
    finally:
        timer.cancel()
        if driver is not None:
            quitter = threading.Thread(target=driver.quit, daemon=True)
            quitter.start()
            quitter.join(30)
        _kill_group(group())
        if getattr(service, "process", None) is not None:
            with contextlib.suppress(Exception):
                service.process.wait(timeout=30)


def _group_gone(pid: int) -> bool:
    try:
        os.killpg(pid, 0)
    except ProcessLookupError:
        return True
    return False


READY = """
const g = document.getElementById('plan');
return !!(window.Plotly && g && g._fullLayout && g._fullLayout.scene
          && g.querySelector('.gl-container canvas'));
"""
STATE = """
const g = document.getElementById('plan');
const i = g.data.findIndex(t => t.uid === 'arm');
const a = g.data[i];
return {active: g._fullLayout.sliders[0].active, x: Array.from(a.x), y: Array.from(a.y), z: Array.from(a.z)};
"""


def _scene_pixels(driver) -> np.ndarray:
    from PIL import Image
    from selenium.webdriver.common.by import By

    element = driver.find_element(By.CSS_SELECTOR, "#plan #scene")  # the 3-D scene's own box
    with Image.open(io.BytesIO(element.screenshot_as_png)) as im:
        return np.asarray(im.convert("RGB")).astype(int)


def _drawn_share(px: np.ndarray) -> float:
    """The share of the scene's pixels that are neither the page's white nor the axes' grey
    background (#f4f4f4) nor near them: what the robot, its path and the grid draw."""
    background = np.array([[255, 255, 255], [244, 244, 244]])
    near = (np.abs(px[:, :, None, :] - background[None, None]).max(axis=3) <= 12).any(axis=2)
    return float(1.0 - near.mean())


def _until(predicate, what: str, timeout: float = WAIT):
    end = time.monotonic() + timeout
    while True:
        value = predicate()
        if value is not None and value is not False:
            return value
        if time.monotonic() > end:
            raise AssertionError(f"{what}: not within {timeout:g} s")
        time.sleep(0.25)


@pytest.fixture(scope="module")
def plan():
    return fb.plan(fb.PlanningProblem(problem="cartesian", tf=10.0), popsize=6, maxiter=2, seed=2,
                   refine=False, record_steps=40)


def test_the_report_opens_offline_in_chromium_and_its_slider_moves_the_arm(plan, tmp_path):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    page = rp.report(plan, tmp_path / "report.html", frames=STEPS)
    roll = plan.rollout
    k = fb.kinematics(plan.problem.robot, roll.theta[-1], base_quat=list(roll.base_quat[-1]),
                      base_pos=list(roll.base_pos[-1]))
    final = np.vstack([roll.base_pos[-1], np.asarray(k.frames)[:, :3, 3], k.ee_pos])
    with chromium(tmp_path) as driver:
        driver.set_page_load_timeout(WAIT)
        driver.set_script_timeout(WAIT)
        driver.execute_cdp_cmd("Network.enable", {})
        driver.execute_cdp_cmd("Network.emulateNetworkConditions",
                               {"offline": True, "latency": 0, "downloadThroughput": -1, "uploadThroughput": -1})
        driver.get(page.as_uri())
        _until(lambda: driver.execute_script(READY), "the figure is drawn")
        # Networking was off: everything came from the file itself.
        names = driver.execute_script("return performance.getEntriesByType('resource').map(e => e.name)")
        assert all(n.startswith(("file:", "data:", "blob:")) for n in names), names

        # The 3-D view is drawn (WebGL draws after the page's load: wait for it).
        first = _until(lambda: (px := _scene_pixels(driver)) is not None and _drawn_share(px) > 0.01 and px,
                       "the 3-D view shows the robot")
        assert driver.execute_script(STATE)["active"] == 0

        # The play button moves the cursor; the pause button stops it.
        play = driver.find_element(By.XPATH, "//*[name()='g' and contains(@class, 'updatemenu-button')]"
                                             "[.//*[name()='text' and contains(., 'play')]]")
        ActionChains(driver).move_to_element(play).click().perform()
        _until(lambda: driver.execute_script(STATE)["active"] > 0, "play moves the slider")
        pause = driver.find_element(By.XPATH, "//*[name()='g' and contains(@class, 'updatemenu-button')]"
                                              "[.//*[name()='text' and contains(., 'pause')]]")
        ActionChains(driver).move_to_element(pause).click().perform()

        # The slider's right end: the last step, the arm at t_f.
        rail = driver.find_element(By.CSS_SELECTOR, "#plan .slider-rail-rect")
        ActionChains(driver).move_to_element_with_offset(rail, rail.size["width"] // 2 - 1, 0).click().perform()
        state = _until(lambda: (s := driver.execute_script(STATE))["active"] == STEPS - 1 and s,
                       "the slider's last step is taken")
        time.sleep(1.0)  # a play started before pause may still be on its way
        state = _until(lambda: (s := driver.execute_script(STATE))["active"] == STEPS - 1 and s,
                       "the slider stays at its last step")
        drawn = np.column_stack([state["x"], state["y"], state["z"]])
        np.testing.assert_allclose(drawn, final, rtol=1e-5, atol=1e-6)
        last = _until(lambda: (px := _scene_pixels(driver)).shape == first.shape
                      and np.mean(np.abs(px - first).max(axis=2) > 40) > 0.002 and px,
                      "the 3-D view changes with the slider")
        assert _drawn_share(last) > 0.01

        SHOT.parent.mkdir(parents=True, exist_ok=True)
        driver.execute_script("window.scrollTo(0, 0)")
        driver.save_screenshot(str(SHOT))
        errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
        assert not errors, errors
        group = driver.process_group
    # No process of the browser's is left.
    _until(lambda: _group_gone(group), "the browser's processes end", timeout=30)

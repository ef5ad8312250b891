"""The playground (`experiments serve`) in a real headless Chromium: type a spec, see the arrows and
the score `query --json` gives, a caret diagnostic for a bad spec, another world, a shared URL."""

import json
import os
import re
import subprocess
from pathlib import Path

import pytest

# CI sets MORL_REQUIRE_BROWSER=1: there a missing browser or Selenium is a failure, not a skip.
REQUIRED = os.environ.get("MORL_REQUIRE_BROWSER") == "1"


def unavailable(why: str):
    if REQUIRED:
        pytest.fail(why)
    pytest.skip(why, allow_module_level=True)


try:
    import selenium  # noqa: F401
except ImportError:
    unavailable("needs selenium (pip install selenium)")
from selenium import webdriver  # noqa: E402
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.support.ui import Select, WebDriverWait  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
CHROMEDRIVER = os.environ.get("CHROMEDRIVER", "/usr/bin/chromedriver")
SPEC = "o2 >= 1 & o3"


def experiments() -> list:
    exe = os.environ.get("MORL_EXPERIMENTS")
    if not exe:
        unavailable("set MORL_EXPERIMENTS to a built experiments binary")
    return [exe]


@pytest.fixture(scope="module")
def server():
    """`experiments serve --port 0` with every shipped agent; yields its base URL."""
    proc = subprocess.Popen(
        experiments() + ["serve", "--port", "0"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        url = None
        for line in proc.stdout:
            m = re.search(r"listening on (http://\S+)", line)
            if m:
                url = m.group(1).rstrip("/")
                break
        assert url, f"the server printed no address: {proc.stderr.read()}"
        yield url
    finally:
        proc.terminate()
        proc.wait(timeout=30)


@pytest.fixture(scope="module")
def browser():
    if not (Path(CHROMIUM).exists() and Path(CHROMEDRIVER).exists()):
        unavailable("needs Debian's chromium and chromium-driver")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1300,1500"):
        opts.add_argument(arg)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    yield driver
    driver.quit()


def query_json(agent: str, spec: str) -> dict:
    out = subprocess.run(
        experiments() + ["query", "--agent", agent, spec, "--json"],
        cwd=ROOT, capture_output=True, text=True, check=True,
    )
    return json.loads(out.stdout)


def wait_drawn(driver, timeout=60):
    """Waits until the page has drawn a query's view (body[data-ready="1"] and arrows on the map)."""
    WebDriverWait(driver, timeout).until(
        lambda d: d.find_element(By.TAG_NAME, "body").get_attribute("data-ready") == "1"
        and d.find_elements(By.CSS_SELECTOR, "#map .arrow.agent")
    )


def type_spec(driver, text):
    box = driver.find_element(By.ID, "spec")
    box.clear()
    box.send_keys(text)


def test_type_a_spec_see_the_policy_and_the_clis_score(server, browser, tmp_path):
    browser.get(server + "/")
    Select(browser.find_element(By.ID, "world")).select_by_value("nav-12x12-o3")
    Select(browser.find_element(By.ID, "agent")).select_by_value("12x12-o3")
    browser.execute_script("document.body.dataset.ready = '0'")
    type_spec(browser, SPEC)
    wait_drawn(browser)
    WebDriverWait(browser, 30).until(
        lambda d: d.find_element(By.ID, "normalised").text.strip() != ""
    )
    cli = query_json("12x12-o3", SPEC)
    assert browser.find_element(By.ID, "normalised").text.strip() == f"{cli['normalised']:.4f}"
    assert len(browser.find_elements(By.CSS_SELECTOR, "#map .arrow.agent")) == 144

    # A bad spec: the parser's caret message, as the CLI renders it.
    type_spec(browser, "o1 & & o2")
    WebDriverWait(browser, 30).until(lambda d: "^" in d.find_element(By.ID, "check").text)
    assert "bad" in browser.find_element(By.ID, "check").get_attribute("class")

    # The shared URL holds world, agent and spec: reloading it gives the same view.
    browser.execute_script("document.body.dataset.ready = '0'")
    type_spec(browser, SPEC)
    wait_drawn(browser)
    assert "bad" not in browser.find_element(By.ID, "check").get_attribute("class")
    WebDriverWait(browser, 30).until(lambda d: "spec=" in d.current_url)
    shared = browser.current_url
    browser.get(shared)
    wait_drawn(browser)
    assert Select(browser.find_element(By.ID, "world")).first_selected_option.get_attribute("value") == "nav-12x12-o3"
    assert Select(browser.find_element(By.ID, "agent")).first_selected_option.get_attribute("value") == "12x12-o3"
    assert browser.find_element(By.ID, "spec").get_attribute("value") == SPEC
    WebDriverWait(browser, 30).until(
        lambda d: d.find_element(By.ID, "normalised").text.strip() == f"{cli['normalised']:.4f}"
    )
    shot = Path(os.environ.get("PLAYGROUND_SCREENSHOT", tmp_path / "playground.png"))
    shot.parent.mkdir(parents=True, exist_ok=True)
    browser.save_screenshot(str(shot))
    assert shot.stat().st_size > 10_000

    # Another world (5x5 with 4 objectives: its one agent), the spec kept, the view redrawn on
    # its map with the CLI's numbers.
    browser.execute_script("document.body.dataset.ready = '0'")
    Select(browser.find_element(By.ID, "world")).select_by_value("nav-5x5-o4")
    wait_drawn(browser)
    agent = Select(browser.find_element(By.ID, "agent")).first_selected_option.get_attribute("value")
    assert agent == "5x5-o4", agent
    assert browser.find_element(By.ID, "spec").get_attribute("value") == SPEC
    assert len(browser.find_elements(By.CSS_SELECTOR, "#map .arrow.agent")) == 25
    assert "world=nav-5x5-o4" in browser.current_url and "agent=5x5-o4" in browser.current_url
    five = query_json("5x5-o4", SPEC)
    WebDriverWait(browser, 30).until(
        lambda d: d.find_element(By.ID, "normalised").text.strip() == f"{five['normalised']:.4f}"
    )

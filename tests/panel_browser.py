"""Drive `ftc panel` in Debian's headless Chromium (Selenium + chromium-driver): start the
server, open pages, edit cells, click Run and time it until the plots are drawn.

Shared by tests/test_panel_browser.py and bench/panel_latency.py.  Every wait is bounded.
"""
from __future__ import annotations

import contextlib
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

CHROMIUM = Path("/usr/bin/chromium")
DRIVER = Path("/usr/bin/chromedriver")
# the closed network makes Chromium stall on its background services without these
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--window-size=1700,1300")
ROOT = Path(__file__).resolve().parent.parent
SERVER_START = 120.0   # s: first start compiles the robot's library
WAIT = 30.0            # s: any one thing in the page
GRAPHS = ("fig-position", "fig-torque", "fig-estimates", "fig-sensors")


def available() -> str | None:
    """Why the browser tests cannot run here, or None."""
    for path in (CHROMIUM, DRIVER):
        if not path.exists():
            return f"{path} missing (make browser installs chromium and chromium-driver)"
    return None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def panel_server(*args: str):
    """`ftc panel` on a free port of 127.0.0.1; yields its URL."""
    port = free_port()
    log = tempfile.TemporaryFile()
    proc = subprocess.Popen([sys.executable, "-m", "ftc_core.cli", "panel", "--port", str(port), *args],
                            cwd=ROOT, stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}/"
    try:
        deadline = time.monotonic() + SERVER_START
        while True:
            if proc.poll() is not None:
                log.seek(0)
                raise RuntimeError(f"ftc panel exited ({proc.returncode}): {log.read().decode()[-2000:]}")
            try:
                with urllib.request.urlopen(url, timeout=5) as response:
                    if response.status == 200:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                raise TimeoutError(f"ftc panel did not answer on {url} within {SERVER_START:g} s")
            time.sleep(0.3)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)
        log.close()


@contextlib.contextmanager
def chromium(download_dir: Path):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    with tempfile.TemporaryDirectory(prefix="ftc-chromium-") as profile:
        for flag in FLAGS + (f"--user-data-dir={profile}",):
            options.add_argument(flag)
        options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
        options.add_experimental_option("prefs", {"download.default_directory": str(download_dir),
                                                  "download.prompt_for_download": False})
        driver = webdriver.Chrome(service=Service(str(DRIVER)), options=options)
        try:
            driver.set_page_load_timeout(WAIT)
            driver.set_script_timeout(WAIT)
            driver.execute_cdp_cmd("Browser.setDownloadBehavior", {"behavior": "allow",
                                                                   "downloadPath": str(download_dir)})
            yield driver
        finally:
            driver.quit()


def wait_for(predicate, what: str, timeout: float = WAIT, poll: float = 0.05):
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise TimeoutError(f"waited {timeout:g} s for {what}")
        time.sleep(poll)


# Every graph's 'plotly_afterplot' recorded with the figure's meta (the run's token).
WATCH_PLOTS = """
window.__drawn = window.__drawn || {};
for (const id of arguments[0]) {
  const gd = document.querySelector('#' + id + ' .js-plotly-plot');
  if (!gd || !gd.on) return false;
  if (!gd.__ftcWatched) {
    gd.on('plotly_afterplot', () => {
      const meta = gd.layout && gd.layout.meta;
      const seen = window.__drawn[id];
      if (!seen || seen.meta !== meta) window.__drawn[id] = {meta: meta, t: performance.now()};
    });
    gd.__ftcWatched = true;
  }
}
return true;
"""
CLICK = "window.__clickAt = performance.now(); document.getElementById(arguments[0]).click(); return true;"
DRAWN = """
const token = document.getElementById('run-token').textContent;
if (!token || token === arguments[1]) return null;
const times = [];
for (const id of arguments[0]) {
  const d = window.__drawn[id];
  if (!d || d.meta !== token) return null;
  times.push(d.t);
}
return {token: token, latency_ms: Math.max(...times) - window.__clickAt};
"""


def open_panel(driver, url: str) -> None:
    driver.get(url)
    wait_for(lambda: driver.execute_script(WATCH_PLOTS, list(GRAPHS)), "the page and its graphs")


def token(driver) -> str:
    return driver.execute_script("return document.getElementById('run-token').textContent;")


def renderer_cpu(driver) -> float:
    """CPU seconds the page's renderer process has used (Chrome's Performance.getMetrics)."""
    metrics = driver.execute_cdp_cmd("Performance.getMetrics", {})["metrics"]
    return next(m["value"] for m in metrics if m["name"] == "ProcessTime")


def run_and_time(driver) -> dict:
    """Click Run; when every graph has drawn this run: {token, latency_ms (click to the last
    graph's afterplot), server_cpu_s (the callback's), browser_cpu_s (the renderer's meanwhile)}."""
    before = token(driver)
    driver.execute_cdp_cmd("Performance.enable", {})
    driver.execute_script("window.__drawn = {};")
    driver.execute_script(WATCH_PLOTS, list(GRAPHS))
    start = renderer_cpu(driver)
    driver.execute_script(CLICK, "run")
    done = wait_for(lambda: driver.execute_script(DRAWN, list(GRAPHS), before), "the run's plots")
    done["browser_cpu_s"] = renderer_cpu(driver) - start
    done["traces"] = driver.execute_script(
        "return arguments[0].reduce((n, id) => n + document.querySelector('#' + id + ' .js-plotly-plot').data.length, 0);",
        list(GRAPHS))
    done["server_cpu_s"] = float(driver.execute_script("return document.getElementById('run-cpu').textContent;"))
    return done


def click(driver, element_id: str) -> None:
    driver.execute_script("document.getElementById(arguments[0]).click();", element_id)


def message(driver) -> str:
    return driver.find_element("id", "message").text


def table_rows(driver, table_id: str) -> list[list[str]]:
    """The text of a DataTable's body cells, row by row."""
    return driver.execute_script("""
        return [...document.querySelectorAll('#' + arguments[0] + ' tr')]
          .map(tr => [...tr.querySelectorAll('td')].map(td => td.innerText.trim()))
          .filter(r => r.length);""", table_id)


def set_cell(driver, table_id: str, row: int, column: str, text: str) -> None:
    """Type text into a DataTable cell (select it, type, Enter)."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys

    cells = driver.find_elements("css selector", f'#{table_id} td[data-dash-column="{column}"]')
    ActionChains(driver).click(cells[row]).perform()
    ActionChains(driver).send_keys(text).send_keys(Keys.ENTER).perform()


def set_input(driver, element_id: str, text: str) -> None:
    from selenium.webdriver.common.keys import Keys

    box = driver.find_element("id", element_id)
    box.send_keys(Keys.CONTROL, "a")
    box.send_keys(text)


def console_errors(driver) -> list[str]:
    return [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def resources(driver) -> list[str]:
    return driver.execute_script("return performance.getEntriesByType('resource').map(e => e.name);")


def latency(runs: int = 5) -> dict:
    """The Run-to-plots latency of fig16 with the three preset variants (ftc, no ftc,
    fault-free; 12 s at 1 kHz): every run's wall time (ms), their median and max, and the
    median CPU seconds of the server's callback and of the browser's renderer."""
    with tempfile.TemporaryDirectory() as downloads, panel_server() as url, chromium(Path(downloads)) as driver:
        open_panel(driver, url)
        click(driver, "preset-variants")
        wait_for(lambda: len(table_rows(driver, "variants")) == 3, "three variants")
        return summarise([run_and_time(driver) for _ in range(runs + 1)][1:])    # the first warms the page


def summarise(runs: list[dict]) -> dict:
    times = [r["latency_ms"] for r in runs]
    server = statistics.median(r["server_cpu_s"] for r in runs)
    browser = statistics.median(r["browser_cpu_s"] for r in runs)
    return {"runs_ms": times, "median_ms": statistics.median(times), "max_ms": max(times),
            "runs_cpu_s": [round(r["server_cpu_s"] + r["browser_cpu_s"], 3) for r in runs],
            "server_cpu_s": server, "browser_cpu_s": browser, "cpu_s": server + browser,
            "traces": runs[-1]["traces"]}


if __name__ == "__main__":
    print(latency())

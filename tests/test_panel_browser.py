"""`ftc panel` in a real browser: Debian's headless Chromium driven by Selenium.

The page opens on fig16 (12 s, the waist's primary encoder 0.3 rad off from 5 s).  Every wait
is bounded (panel_browser.WAIT, SERVER_START).  FTC_PANEL_SCREENSHOT=PATH keeps the
screenshot (make panel-screenshot writes docs/panel.png, shown in the README).
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import panel_browser as pb

pytestmark = pytest.mark.skipif(pb.available() is not None, reason=pb.available() or "")


@pytest.fixture(scope="module")
def downloads(tmp_path_factory):
    return tmp_path_factory.mktemp("downloads")


@pytest.fixture(scope="module")
def browser(downloads):
    with pb.panel_server() as url, pb.chromium(downloads) as driver:
        driver.ftc_url = url
        yield driver


@pytest.fixture
def page(browser, downloads):
    for f in downloads.iterdir():
        f.unlink()
    browser.get_log("browser")                     # drop the previous test's entries
    pb.open_panel(browser, browser.ftc_url)
    pb.click(browser, "preset-variants")           # ftc / no ftc / fault-free
    pb.wait_for(lambda: [r[1] for r in pb.table_rows(browser, "variants")] == ["ftc", "no ftc", "fault-free"],
                "the three preset variants")
    return browser


def metrics_of(driver) -> dict:
    """The metrics table: {(variant, joint): {column: text}}."""
    from ftc_core.panel.layout import METRIC_COLUMNS

    names = [k for k, _ in METRIC_COLUMNS]
    return {(r[0], r[1]): dict(zip(names, r[2:])) for r in pb.table_rows(driver, "metrics")}


def mrad(text: str) -> float:
    return float(re.match(r"^([-0-9.e+]+) mrad$", text).group(1))


def plotted(driver, graph: str) -> list[float]:
    """Per trace of a graph, the sum of the y values Plotly drew (its decoded full data)."""
    return driver.execute_script("""
        const gd = document.querySelector('#' + arguments[0] + ' .js-plotly-plot');
        return gd._fullData.map(tr => Array.from(tr.y || []).reduce((a, b) => a + (b || 0), 0));""", graph)


def wait_download(folder: Path, suffix: str, timeout: float = pb.WAIT) -> Path:
    return pb.wait_for(lambda: next((p for p in folder.iterdir() if p.name.endswith(suffix)), None),
                       f"a downloaded *{suffix}", timeout=timeout, poll=0.2)


def test_page_is_served_offline_and_runs_without_console_errors(page):
    origin = page.ftc_url.rstrip("/")
    pb.run_and_time(page)
    outside = [u for u in pb.resources(page) if not u.startswith(origin)]
    assert outside == [], f"resources from elsewhere than the panel's server: {outside}"
    assert pb.console_errors(page) == []
    assert len(metrics_of(page)) == 3


def test_changing_a_fault_changes_the_plots_and_the_metrics(page, tmp_path):
    pb.run_and_time(page)
    before, plot_before = metrics_of(page), plotted(page, "fig-position")
    assert pb.table_rows(page, "faults")[0][7] == "0.3"
    pb.set_cell(page, "faults", 0, "magnitude", "0.6")
    pb.wait_for(lambda: pb.table_rows(page, "faults")[0][7] == "0.6", "the new magnitude in the table")
    pb.run_and_time(page)
    after, plot_after = metrics_of(page), plotted(page, "fig-position")
    assert plot_after != plot_before
    # without sensor FTC the waist follows the faulty reading: twice the offset, twice the error
    ratio = mrad(after[("no ftc", "waist")]["rms_error_after"]) / mrad(before[("no ftc", "waist")]["rms_error_after"])
    assert 1.8 < ratio < 2.2, (before, after)
    # with it, the faulty primary is still isolated and the fault-free run is untouched
    assert after[("ftc", "waist")]["isolated_encoder"] == "primary"
    assert after[("fault-free", "waist")] == before[("fault-free", "waist")]
    assert pb.console_errors(page) == []
    shot = Path(os.environ.get("FTC_PANEL_SCREENSHOT") or tmp_path / "panel.png")
    shot.parent.mkdir(parents=True, exist_ok=True)
    page.save_screenshot(str(shot))
    assert shot.stat().st_size > 50_000


def test_saved_scenario_gives_the_same_metrics_with_ftc_run(page, downloads, tmp_path):
    from ftc_core.panel.app import claim_rows, metric_rows

    pb.set_cell(page, "faults", 0, "t0", "4.0")
    pb.wait_for(lambda: pb.table_rows(page, "faults")[0][6] == "4.0", "the new fault time")
    pb.run_and_time(page)
    shown = pb.table_rows(page, "metrics")
    claims = pb.table_rows(page, "claims")
    pb.click(page, "save")
    saved = wait_download(downloads, ".toml")
    assert saved.name == "fig16.toml"
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "ftc_core.cli", "run", str(saved), "--out", str(out), "--quiet"],
                          capture_output=True, text=True, timeout=300, cwd=pb.ROOT)
    assert done.returncode == 0, done.stderr
    result = json.loads((out / "metrics.json").read_text())
    assert [list(r.values()) for r in metric_rows(result, result["focus"])] == shown
    assert [list(r.values()) for r in claim_rows(result)] == claims
    assert result["variants"]["ftc"]["faults"] == ["sensor waist primary offset 0.3 rad at 4 s"]

    pb.set_cell(page, "faults", 0, "t0", "6.0")    # "Open a file…" the saved one: its t0 is back
    pb.wait_for(lambda: pb.table_rows(page, "faults")[0][6] == "6.0", "an edit before opening the file")
    page.find_element("css selector", "#upload input[type=file]").send_keys(str(saved))
    pb.wait_for(lambda: pb.table_rows(page, "faults")[0][6] == "4.0", "the opened file's fault time")
    assert [r[1] for r in pb.table_rows(page, "variants")] == ["ftc", "no ftc", "fault-free"]

    pb.click(page, "results")                      # what ftc run writes, zipped
    archive = wait_download(downloads, "-results.zip", timeout=240)
    names = set(zipfile.ZipFile(archive).namelist())
    assert {"metrics.json", "traces.csv", "position.png", "position.csv", "fig16.toml"} <= names


def test_a_bad_value_is_shown_as_the_loaders_message_and_the_server_keeps_serving(page, tmp_path):
    from ftc_core import scenario

    first = pb.run_and_time(page)["token"]
    pb.set_input(page, "field-duration", "abc")
    pb.click(page, "run")
    shown = pb.wait_for(lambda: pb.message(page), "a message")
    bad = tmp_path / "fig16.toml"                  # the same value in a file, read by the loader
    bad.write_text(scenario.resolve("fig16").read_text().replace("duration = 12.0", 'duration = "abc"'))
    with pytest.raises(scenario.ScenarioError) as loader:
        scenario.load(bad)
    assert shown == str(loader.value).replace(str(bad), "fig16.toml")
    assert shown.startswith("fig16.toml: field 'duration': ") and "abc" in shown
    assert pb.token(page) == first                 # the plots stay those of the last run
    pb.set_input(page, "field-duration", "12")
    assert pb.run_and_time(page)["token"] != first
    assert pb.message(page) == ""


def test_two_tabs_do_not_interfere(page):
    pb.run_and_time(page)
    first_tab, mine = page.current_window_handle, metrics_of(page)
    page.switch_to.new_window("tab")
    try:
        pb.open_panel(page, page.ftc_url)
        pb.set_cell(page, "faults", 0, "magnitude", "0.1")
        pb.wait_for(lambda: pb.table_rows(page, "faults")[0][7] == "0.1", "the other tab's magnitude")
        pb.run_and_time(page)
        theirs = metrics_of(page)
        assert set(theirs) != set(mine)            # six variants there (fig16's), three here
        page.switch_to.window(first_tab)
        assert pb.table_rows(page, "faults")[0][7] == "0.3"
        assert metrics_of(page) == mine
        pb.run_and_time(page)
        assert metrics_of(page) == mine
    finally:
        for handle in page.window_handles:
            if handle != first_tab:
                page.switch_to.window(handle)
                page.close()
        page.switch_to.window(first_tab)


# CPU seconds per Run measured here (bench/panel_latency.py, medians of 7) under load
# averages of 3.5-7 on the 2 cores: 0.95-1.2 s (server 0.32-0.43 s, browser 0.63-0.83 s).  The
# bound guards against a regression; it is not the 1 s target, which
# bench/panel_latency.py reports against.
CPU_BOUND_S = 2.5


def test_run_to_plots_latency(page):
    """Click Run to the last graph drawn, fig16 with three variants (12 s each), median of 5.
    Wall time grows with the machine's load; the CPU seconds of a run (the server's callback
    plus the browser's renderer) much less, and on an idle machine the wall time is about
    their sum (the two run one after the other)."""
    pb.run_and_time(page)                          # the first run of a page loads Plotly's chunks
    result = pb.summarise([pb.run_and_time(page) for _ in range(5)])
    load = os.getloadavg()[0] / os.cpu_count()
    print(f"Run to plots: median {result['median_ms']:.0f} ms (runs {', '.join(f'{t:.0f}' for t in result['runs_ms'])}"
          f" ms); CPU {result['server_cpu_s']:.2f} s server + {result['browser_cpu_s']:.2f} s browser; load average "
          f"per core {load:.2f}")
    assert 0 < result["server_cpu_s"] and 0 < result["browser_cpu_s"]
    assert result["cpu_s"] <= CPU_BOUND_S, result
    assert result["median_ms"] >= 1e3 * result["server_cpu_s"]     # the click waits for the server

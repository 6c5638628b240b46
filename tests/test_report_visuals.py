"""The report as a control engineer reads it: distinct, consistent variant colours, at most a
few variants per axis, thresholds in a colour no trace uses, torque means over the chatter,
D and eta plotted, fault edges and isolation instants marked -- and the page itself, opened in
Debian's headless Chromium (mk/browser.mk): every image loads, no console errors, a
screenshot that is not blank."""
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ftc_core import plots
from ftc_core.design import detection_threshold
from ftc_core.cli import main
from ftc_core.scenario import load

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
PROBE = """<script>
window.__errors = [];
window.addEventListener('error', e => window.__errors.push(String(e.message || (e.target && e.target.alt))), true);
window.addEventListener('load', () => {
  const images = [...document.images];
  document.body.dataset.images = images.length;
  document.body.dataset.broken = JSON.stringify(images.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.alt));
  document.body.dataset.errors = JSON.stringify(window.__errors);
});
</script>"""


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    assert main(["report", "--out", str(out), "--quiet", "--only", "fig11", "--only", "fig15"]) == 0
    return out


def test_variant_styles_are_distinct_and_never_the_threshold_colour():
    styles = [plots.variant_style(k) for k in range(24)]
    assert len({(s["color"], s["ls"]) for s in styles}) == 24
    assert all(s["color"] not in (plots.THRESHOLD["color"], plots.LIMIT["color"]) for s in styles)


@pytest.mark.parametrize("count, sizes", [(1, [1]), (3, [3]), (4, [2, 2]), (6, [3, 3]), (7, [3, 2, 2])])
def test_at_most_a_few_variants_per_axis(count, sizes):
    assert [len(g) for g in plots._groups(list(range(count)))] == sizes


def test_moving_average_keeps_the_mean_and_removes_the_chatter():
    x = 3.0 + np.where(np.arange(1000) % 2, 1.0, -1.0)          # 1 kHz chatter of +-1 around 3
    m = plots.moving_average(x, 20)
    assert np.abs(m - 3.0).max() < 0.1 and np.abs(x - 3.0).min() == 1.0


def test_every_fault_edge_is_found_with_its_direction():
    sc = load("fig11")
    t = np.arange(0.0, sc.duration, sc.dt)
    edges = plots.fault_edges(sc.variants, t)
    assert [k for _, k in edges] == ["on", "off"] * (len(edges) // 2) + ["on"] * (len(edges) % 2)
    assert edges[0][0] == pytest.approx(3.0) and len(edges) == 7


def test_the_plots_carry_d_eta_thresholds_and_means(report):
    iso = plots.read_csv(report / "fig15" / "isolation.csv")
    # fig15 runs the shipped default: thresholds derived from its 48 counts/degree and 0.1 mrad noise
    thr = detection_threshold(np.radians(1 / 48), 1e-4)
    assert np.allclose(iso["thr_disagree:waist"], thr, rtol=1e-9) and "eta_primary:shoulder:shoulder incipient" in iso
    assert iso["thr_injection:shoulder"][0] > 0 and np.all(iso["-thr_injection:shoulder"] == -iso["thr_injection:shoulder"])
    assert "D:shoulder:waist abrupt" not in iso                  # only the runs that concern the joint
    tau = plots.read_csv(report / "fig11" / "torque.csv")
    assert any(k.startswith("tau_mean:shoulder:") for k in tau)
    data = json.loads((report / "fig15" / "metrics.json").read_text())
    assert data["plots"] == ["position.png", "torque.png", "residuals.png", "isolation.png", "active_sensor.png"]


def test_the_page_is_stamped_and_its_units_do_not_wrap(report):
    text = (report / "report.html").read_text()
    assert re.search(r"ftc 0\.1\.0[^<]*\d{4}-\d\d-\d\d \d\d:\d\d UTC", text)
    assert "white-space:nowrap" in text and "`" not in re.sub(r"<code>.*?</code>", "", text)
    assert "<code>&lt;robot&gt;_ftc_tick</code>" in text


def _chromium(*args, timeout=120):
    if not Path(CHROMIUM).exists():
        pytest.fail("Debian's chromium is missing: run `make browser` (make test does)")
    return subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                           "--enable-logging=stderr", "--v=0", "--virtual-time-budget=10000", *args],
                          capture_output=True, text=True, timeout=timeout)


def test_the_page_in_headless_chromium(report, tmp_path):
    page = tmp_path / "probe.html"
    page.write_text((report / "report.html").read_text().replace("</head>", PROBE + "</head>", 1))
    proc = _chromium("--dump-dom", page.as_uri())
    body = re.search(r"<body([^>]*)>", proc.stdout).group(1)
    attrs = {k: json.loads(v.replace("&quot;", '"')) for k, v in re.findall(r'data-(\w+)="([^"]*)"', body)}
    expected = sum(len(json.loads((report / n / "metrics.json").read_text())["plots"]) for n in ("fig11", "fig15"))
    assert attrs["images"] == expected and attrs["broken"] == [] and attrs["errors"] == [], attrs
    console = [line for line in proc.stderr.splitlines() if ":CONSOLE" in line]
    assert not console, console
    shot = tmp_path / "report.png"
    _chromium(f"--screenshot={shot}", "--window-size=1280,2400", (report / "report.html").as_uri())
    import matplotlib.image

    img = matplotlib.image.imread(shot)
    grey = img[..., :3].mean(axis=2)
    assert img.shape[:2] == (2400, 1280) and grey.std() > 0.05 and (grey < 0.5).mean() > 0.002

"""The browser viewer (``gebeam view``): what the page holds, checked against the results, and the
page itself driven in a real headless chromium (Debian's, through selenium and chromedriver).

Data checks are exact to float32, the precision the page stores (the arrays are decoded from
the page's base64 the way the page decodes them).  Physics check of the section colours: a
straight cantilever under an axial dead tip force F is in uniform tension, N3 = F in every
element (statics, n' = 0), so its nodal averages are F at every node, to the Newton tolerance.
"""

from __future__ import annotations

import base64
import io
import json
import re
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np
import pytest

import gebeam as gb
from gebeam.io.hdf5 import ResultsWriter, load_results
from gebeam.view import chains, view_data, write_view

SEC = gb.Section(EA=1e3, GA1=1e3, GA2=1e3, EI1=2.0, EI2=3.0, GJ=2.0, rhoA=1.0, rhoI=(0.01, 0.01, 0.02))
CHROMIUM, CHROMEDRIVER = shutil.which("chromium"), shutil.which("chromedriver")


def f32(b64):
    return np.frombuffer(base64.b64decode(b64), dtype="<f4")


def swinging(n_elements=8):
    """A flexible cantilever swung by a tip force: large motion in a few steps."""
    beam = gb.Line("arm", (0, 0, 0), (1, 0, 0), n_elements=n_elements, section=SEC)
    return gb.Model(beams=[beam], supports=[gb.Clamped("arm.start")],
                    loads=[gb.PointLoad("arm.end", force=(0, 2.0, 1.0))])


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    path = tmp_path_factory.mktemp("view") / "swing.h5"
    writer = ResultsWriter(path, model_text="", meta={})
    fresh = gb.run(swinging(), gb.Analysis(t_end=1.0, dt=0.05), observer=writer)
    writer.close("completed")
    return path, fresh


def test_page_data_are_the_results(stored):
    path, fresh = stored
    with load_results(path) as res:
        d = view_data(res)
    nt, F = fresh.n_steps, d["n_frames"]
    assert F == nt and d["t"] == list(fresh.t)
    assert d["breaks"] == [] and d["n_drawn"] == fresh.X.shape[0]  # one chain, every node
    order = chains(fresh)[0]
    assert np.array_equal(order, np.arange(fresh.X.shape[0]))  # nodes along the beam
    x = f32(d["x"]).reshape(F, -1, 3)
    assert np.array_equal(x, fresh.data["x"][:, order].astype(np.float32))
    q = {e["name"]: e for e in d["quantities"]}
    speed = f32(q["speed"]["data"]).reshape(F, -1)
    assert np.array_equal(speed, np.linalg.norm(fresh.data["v"][:, order], axis=-1).astype(np.float32))
    exact = np.linalg.norm(fresh.data["v"], axis=-1)  # the colour range: of the float64 values
    assert q["speed"]["range"] == [float(exact.min()), float(exact.max())]
    # the triads: t_i = R(q) e_i at the triad nodes
    T = d["n_triads"]
    R = f32(d["triads"]).reshape(F, T, 3, 3)
    nodes = order[d["triad_nodes"]]
    assert np.array_equal(R, fresh.rotation_matrices[:, nodes].transpose(0, 1, 3, 2).astype(np.float32))
    # the history shown first: the single-node set nearest the node that moves most, the tip
    h = d["history"]
    assert h["nodes"][h["node"]] == "arm.end"
    tip = h["values"]["speed"][h["node"]]
    assert np.array_equal(f32(tip), np.linalg.norm(fresh.data["v"][:, -1], axis=-1).astype(np.float32))
    assert set(q) == {"speed", "angular_speed", "displacement", "N1", "N2", "N3", "M1", "M2", "M3",
                      "Gamma1", "Gamma2", "Gamma3", "K1", "K2", "K3"}


def test_axial_force_colour_of_a_cantilever_in_tension():
    F_tip = 3.0
    beam = gb.Line("bar", (0, 0, 0), (2, 0, 0), n_elements=6, order=2, section=SEC)
    model = gb.Model(beams=[beam], supports=[gb.Clamped("bar.start")],
                     loads=[gb.PointLoad("bar.end", force=(F_tip, 0, 0))])
    d = view_data(gb.solve_static(model, n_steps=2), color="N3")
    q = {e["name"]: e for e in d["quantities"]}
    N3 = f32(q["N3"]["data"]).reshape(d["n_frames"], -1)
    # float32 of F (7 digits) and the Newton tolerance 1e-9 of the force scale
    assert np.allclose(N3[-1], F_tip, rtol=1e-6, atol=0)
    N3_tip = f32(d["history"]["values"]["N3"][d["history"]["nodes"].index("bar.end")])
    assert np.allclose(N3_tip[-1], F_tip, rtol=1e-6, atol=0)


def test_big_results_are_subsampled_and_the_page_says_so():
    res = gb.run(swinging(40), gb.Analysis(t_end=0.5, dt=0.05))
    d = view_data(res, max_frames=4, max_nodes=9, max_triads=3, max_history=5)
    assert d["t"] == [res.t[0], res.t[3], res.t[7], res.t[10]]  # evenly spaced, first and last
    x = f32(d["x"]).reshape(4, -1, 3)
    assert x.shape[1] == 9
    assert np.array_equal(x[-1, [0, -1]], res.data["x"][-1, [0, 40]].astype(np.float32))  # both ends
    assert d["n_triads"] == 3 and f32(d["history"]["t"]).size == 5
    notes = " ".join(d["notes"])
    assert "4 of 11 stored steps" in notes and "9 of 41 nodes" in notes and "5 of 11" in notes


def test_chains_of_a_frame():
    sec = SEC
    frame = gb.Polyline("f", [(0, 0, 0), (1, 0, 0), (1, 1, 0)], n_elements=2, order=3, section=sec)
    other = gb.Line("g", (0, 0, 1), (1, 0, 1), n_elements=2, order=2, section=sec)
    res = gb.solve_static(gb.Model(beams=[frame, other], supports=[gb.Clamped("f.start"), gb.Clamped("g.start")]),
                          n_steps=1)
    paths = chains(res)
    assert len(paths) == 2  # the frame's two legs share their corner node: one chain; the line another
    assert [p.size for p in paths] == [13, 5]
    X = res.X
    assert np.allclose(X[paths[0][[0, 6, 12]]], [(0, 0, 0), (1, 0, 0), (1, 1, 0)])
    assert np.all(np.linalg.norm(np.diff(X[paths[0]], axis=0), axis=1) < 0.2)  # neighbours along it


def test_unknown_colour_or_node(stored):
    path, fresh = stored
    with pytest.raises(ValueError, match="unknown quantity; choose from speed"):
        view_data(fresh, color="stress")
    with pytest.raises(ValueError, match="unknown node set 'tipp'"):
        view_data(fresh, node="tipp")
    no_sections = gb.run(swinging(), gb.Analysis(t_end=0.1, dt=0.05, sections=False))
    with pytest.raises(ValueError, match="'N3': choose from speed, angular_speed, displacement$"):
        view_data(no_sections, color="N3")


def test_cli_view(stored, tmp_path):
    path, _ = stored

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "gebeam", *map(str, args)], capture_output=True, text=True)

    out = tmp_path / "page.html"
    p = cli("view", path, "-o", out, "--color", "N3", "--node", "arm.start", "--frames", "5")
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == str(out)
    text = out.read_text()
    data = json.loads(text.split('<script id="gebeam-data" type="application/json">')[1].split("</script>")[0])
    assert data["color"] == "N3" and data["history"]["nodes"][0] == "arm.start" and data["n_frames"] == 5
    assert not re.search(r"<(script|img|iframe)[^>]*\ssrc=|<link", text, re.I)  # one file (the browser test:
    # and nothing fetched)
    errors = ((("-o", out), "exists; use --overwrite"),
              (("--color", "Gama3"), "unknown colour quantity 'Gama3' (did you mean 'Gamma3'?)"),
              (("--node", "arm.ned"), "unknown node set 'arm.ned' (did you mean 'arm.end'?)"),
              (("-o", tmp_path / "p.png"), "unsupported file type"), (("--frames", "1"), "at least 2"))
    for args, msg in errors:
        p = cli("view", path, *args)
        assert p.returncode == 2 and msg in p.stderr and "Traceback" not in p.stderr, (args, p.stderr)


def test_cli_view_without_plotly_names_the_extra(stored, tmp_path, monkeypatch, capsys):
    from gebeam.cli import main

    monkeypatch.setitem(sys.modules, "plotly", None)  # import plotly fails as if it were not installed
    monkeypatch.setitem(sys.modules, "plotly.offline", None)
    assert main(["view", str(stored[0]), "-o", str(tmp_path / "p.html")]) == 2
    err = capsys.readouterr().err
    assert "needs the package plotly" in err and "pip install 'gebeam[view]'" in err
    assert not (tmp_path / "p.html").exists()


# ------------------------------------------------------------------------------------------ browser
@pytest.fixture(scope="module")
def browser():
    if not (CHROMIUM and CHROMEDRIVER):
        pytest.skip("Debian's chromium and chromium-driver are not installed (apt-get install chromium "
                    "chromium-driver; .ci/run installs them)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--enable-unsafe-swiftshader",  # software WebGL (no GPU), without the deprecation warning
                 "--window-size=1400,900"):
        options.add_argument(flag)
    profile = tempfile.mkdtemp(prefix="gebeam-chromium-")
    options.add_argument(f"--user-data-dir={profile}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))  # no driver download
    yield driver
    driver.quit()
    shutil.rmtree(profile, ignore_errors=True)


def _wait(driver, script, timeout=30.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = driver.execute_script(script)
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for: {script}")


def _pixels(element):
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(element.screenshot_as_png)).convert("RGB")).astype(int)


def test_the_page_in_a_headless_browser(browser, stored, tmp_path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    path, fresh = stored
    with load_results(path) as res:
        page = write_view(res, tmp_path / "swing.html", color="displacement")
    browser.get(page.as_uri())
    _wait(browser, "return window.gebeamView && window.gebeamView.ready")
    errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert errors == []
    fetched = browser.execute_script("return performance.getEntriesByType('resource').map(e => e.name)")
    assert fetched == []  # works offline: nothing but the file itself
    assert browser.execute_script("return window.gebeamView.drawn") == 0
    scene = browser.find_element(By.ID, "scene")
    beam_x = "return document.getElementById('scene').data[0].x"
    first = browser.execute_script(beam_x)
    assert np.allclose(first, fresh.data["x"][0, :, 0], rtol=1e-6, atol=0)
    shot0 = _pixels(scene)

    # move the slider as a user does: focus it, press End (the last frame)
    slider = browser.find_element(By.ID, "slider")
    slider.click()
    slider.send_keys(Keys.END)
    last = fresh.n_steps - 1
    _wait(browser, f"return window.gebeamView.drawn === {last}")
    assert browser.find_element(By.ID, "time").text.startswith(f"t = {fresh.t[-1]:.6g}"[:8])
    assert np.allclose(browser.execute_script(beam_x), fresh.data["x"][-1, :, 0], rtol=1e-6, atol=0)
    time.sleep(0.5)  # let WebGL draw the frame
    shot1 = _pixels(scene)
    assert np.count_nonzero(np.any(shot1 != shot0, axis=2)) > 500  # the drawing moved

    # where the beam is: hide its traces (beam and triads) and compare; there the pixels are off the
    # white background, in the colours of the lines
    browser.execute_script("Plotly.restyle(document.getElementById('scene'), {visible: false}, [0, 1, 2, 3])")
    time.sleep(0.5)
    empty = _pixels(scene)
    beam = np.any(shot1 != empty, axis=2)
    off_white = np.any(shot1 < 200, axis=2)  # not the white background nor the lines' light anti-aliased rims
    assert np.count_nonzero(beam & off_white) > 500
    red = np.linalg.norm(shot1 - (214, 39, 40), axis=2) < 40  # the t1 triads' red
    assert np.count_nonzero(red & beam) > 30
    assert np.count_nonzero(np.linalg.norm(empty - (214, 39, 40), axis=2) < 40) == 0
    errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert errors == []

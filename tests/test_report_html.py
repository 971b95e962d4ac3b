"""The HTML report: its content, its zoom levels against the diagnosis's samples, determinism,
the ``--html`` option, and the page in a real headless Chromium (tests/_support/browser.py)."""

from __future__ import annotations

import base64
import json
import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from _support.diagnoses import synthetic_diagnosis
from click.testing import CliRunner

from bgfdi_cli import WHEELS
from bgfdi_cli.cli import main
from bgfdi_cli.report.html import HTML_FILE, _bundle, render_html, write_html_report

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"
RES = ("r1", "r2", "r3")


def levels_doc(text: str) -> dict:
    m = re.search(r'<script type="application/json" id="bgfdi-levels">(.*?)</script>', text, re.S)
    assert m is not None
    return json.loads(m.group(1))


def decode(b64: str, dtype: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(b64), dtype=np.dtype(dtype).newbyteorder("<"))


def figures(text: str) -> dict[str, list[dict]]:
    """The traces of each wheel figure, from the page's calls of its plotting function."""
    out = {}
    for m in re.finditer(r'bgfdiZoom\.plot\("(bgfdi-wheel-\w+)", (\[.*?\]), \{', text, re.S):
        out[m.group(1)] = json.loads(m.group(2))
    return out


class _Cells(HTMLParser):
    """(tag, class, text) of every th/td inside the table with id ``fsm-table``."""

    def __init__(self) -> None:
        super().__init__()
        self.inside, self.cells, self.cur = False, [], None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table" and a.get("id") == "fsm-table":
            self.inside = True
        elif self.inside and tag in ("th", "td"):
            self.cur = [tag, a.get("class") or "", ""]
        elif self.inside and tag == "tr":
            self.cells.append([])

    def handle_data(self, data):
        if self.cur is not None:
            self.cur[2] += data

    def handle_endtag(self, tag):
        if tag == "table":
            self.inside = False
        elif self.inside and tag in ("th", "td") and self.cur is not None:
            self.cells[-1].append(tuple(self.cur))
            self.cur = None


def expected_traces(alarms: list[tuple[str, str]], available: set[str]) -> dict[str, int]:
    """3 traces per available residual (+a, −a, r) and 1 more per residual with alarms."""
    return {f"bgfdi-wheel-{w}": sum(3 + ((w, rk) in alarms) for rk in RES if f"{rk}_{w}" in available)
            for w in WHEELS}


@pytest.fixture(scope="module")
def synth():
    return synthetic_diagnosis(20_000, seed=3)


def test_page_is_deterministic_offline_and_complete(synth, tmp_path):
    write_html_report(synth, tmp_path / "a.html")
    write_html_report(synth, tmp_path / "b.html")
    raw = (tmp_path / "a.html").read_bytes()
    assert raw == (tmp_path / "b.html").read_bytes()
    text = raw.decode("utf-8")
    # self-contained: no file is fetched (plotly.js is inlined: its text is in the page)
    assert not re.search(r"<(script|link|img|iframe)[^>]+(src|href)=", text)
    # the pinned partial bundle with scatter traces only, checked against its sha256, after the text
    banner = f"* plotly.js (basic - minified) v{_bundle.VERSION}"
    assert text.count(banner) == 1 and text.index(banner) > text.index('id="fsm-table"')
    assert _bundle.plotly_bundle("basic") in text and "plotly.js (cartesian" not in text
    assert 'id="verdict">FAULT<' in text and "isolated at 60.200 s" in text
    # every alarm in the table, with its candidates
    assert text.count("<tr><td>rl</td><td>r1</td>") == 1 and "L_rl R_rl voltage_rl" in text
    figs = figures(text)
    assert list(figs) == [f"bgfdi-wheel-{w}" for w in WHEELS]
    alarms = [(a.wheel, a.residual) for a in synth.alarms]
    assert {k: len(v) for k, v in figs.items()} == expected_traces(alarms, set(synth.fsm.residuals))
    # the truth onset is a dashed line on the rl figure, and the alarm's onset a marker with hover
    rl = figs["bgfdi-wheel-rl"]
    markers = [t for t in rl if t["meta"]["role"] == "alarms"]
    assert [t["x"] for t in markers] == [[60.0]] and "raised 60.200 s" in markers[0]["text"][0]
    assert "R_rl onset (truth)" in text
    # no parameter file behind this diagnosis (the reference vehicle's values): said, as a warning
    assert synth.params.origin["source"] == "reference"
    assert '<strong class="warning">nominal reference values of configuration robucar' in text


def test_overview_is_min_max_of_the_samples(synth):
    text = render_html(synth)
    doc = levels_doc(text)
    lv0 = doc["levels"][0]
    r = synth.residuals[:, 0, 2]  # r1_rl
    k, n = lv0["k"], r.size
    assert lv0["n"] == -(-n // k) and lv0["n"] <= 2000
    lo, hi = decode(lv0["series"]["r1_rl"]["lo"], "f4"), decode(lv0["series"]["r1_rl"]["hi"], "f4")
    for i in (0, 1, lv0["n"] // 2, lv0["n"] - 1):  # an oracle bin by bin
        chunk = r[i * k:(i + 1) * k]
        assert lo[i] == np.float32(chunk.min()) and hi[i] == np.float32(chunk.max())
    # the figure's residual trace draws the same bins (min at the bin start, max at its centre)
    trace = next(t for t in figures(text)["bgfdi-wheel-rl"] if t["meta"] == {"series": "r1_rl", "role": "r"})
    y = decode(trace["y"]["bdata"], "f4")
    np.testing.assert_array_equal(y[0::2], lo)
    np.testing.assert_array_equal(y[1::2], hi)
    # finer levels down to every sample (this log is small), each 4x finer
    ks = [lv["k"] for lv in doc["levels"]]
    assert ks[-1] == 1 and all(a > b for a, b in zip(ks, ks[1:], strict=False)) and doc["windows"] == []
    finest = doc["levels"][-1]
    np.testing.assert_array_equal(decode(finest["series"]["r2_fl"]["lo"], "f4"),
                                  synth.residuals[:, 1, 0].astype(np.float32))
    np.testing.assert_array_equal(decode(finest["t"], "f8"), synth.time)


def test_raw_windows_around_onsets_when_the_levels_do_not_reach_every_sample(synth):
    doc = levels_doc(render_html(synth, level_budget=600_000))
    assert doc["levels"][-1]["k"] > 1 and doc["windows"]
    t = synth.time
    spans = [(decode(w["t"], "f8")[0], w["t_end"]) for w in doc["windows"]]
    for onset in (60.0, 19.8):  # the truth onset and both alarm onsets (60.0 s twice)
        assert any(a <= onset <= b for a, b in spans), onset
    w = doc["windows"][0]
    tw = decode(w["t"], "f8")
    i0 = int(np.searchsorted(t, tw[0]))
    np.testing.assert_array_equal(tw, t[i0:i0 + tw.size])
    np.testing.assert_array_equal(decode(w["series"]["r2_fl"]["lo"], "f4"),
                                  synth.residuals[i0:i0 + tw.size, 1, 0].astype(np.float32))
    assert "hi" not in w["series"]["r2_fl"]  # one sample per bin: min = max


def test_levels_read_in_small_chunks_are_the_min_max_of_the_whole_arrays(synth, monkeypatch):
    """A level made a few bins at a time (as from a streamed diagnosis's memory maps) is the
    whole-array min/max downsampling bit for bit, and so is the page."""
    from bgfdi_cli.report._downsample import any_downsample, max_downsample, minmax_downsample
    from bgfdi_cli.report.html import _levels

    whole = render_html(synth)
    monkeypatch.setattr(_levels, "CHUNK_ROWS", 700)  # not a multiple of the bin sizes
    for k in (1, 3, 26, 7000):
        lv = _levels.make_level(synth.time, synth.residuals, synth.thresholds, synth.masked, k)
        n_bins = -(-synth.time.size // k)
        t, lo, hi = minmax_downsample(synth.time, synth.residuals, n_bins)
        np.testing.assert_array_equal(lv.t, t)
        np.testing.assert_array_equal(lv.lo, lo)
        np.testing.assert_array_equal(lv.hi, hi)
        np.testing.assert_array_equal(lv.a, max_downsample(synth.thresholds, n_bins))
        np.testing.assert_array_equal(lv.masked, any_downsample(synth.masked, n_bins))
    assert render_html(synth) == whole


@pytest.mark.parametrize("log", [pytest.param("puncture_rl", marks=pytest.mark.slow), "gappy"])
def test_streamed_diagnosis_writes_the_whole_logs_html(tmp_path, monkeypatch, log):
    """``diagnose --html`` on a log read in blocks of 2000 rows (``BGFDI_STREAM=1``), its levels
    read from the spilled columns a few bins at a time: the whole-log page byte for byte."""
    from _support.stream_logs import gappy_csv

    import bgfdi_cli.diagnosis._stream as stream
    from bgfdi_cli.report.html import _levels

    monkeypatch.setattr(stream, "BLOCK_ROWS", 2000)
    monkeypatch.setattr(_levels, "CHUNK_ROWS", 3000)
    made, make = [], _levels.make_level

    def recording(time, r, *args):
        made.append((len(time), isinstance(r, np.memmap)))
        return make(time, r, *args)

    monkeypatch.setattr(_levels, "make_level", recording)
    src = SAMPLES / "puncture_rl.csv.gz" if log == "puncture_rl" else gappy_csv(tmp_path)
    pages = []
    for mode in ("0", "1"):
        out = tmp_path / f"out{mode}"
        r = CliRunner().invoke(main, ["-q", "diagnose", str(src), "-o", str(out), "--no-report", "--html",
                                      "--exit-zero"], env={"BGFDI_STREAM": mode}, catch_exceptions=False)
        assert r.exit_code == 0, r.output
        pages.append((out / HTML_FILE).read_bytes())
    assert pages[0] == pages[1]
    n_levels = len(levels_doc(pages[0].decode("utf-8"))["levels"])
    assert n_levels >= 2
    # the whole-log levels: from arrays in memory, then from the spilled columns' memory maps
    n = made[0][0]
    assert [m for m in made if m[0] == n] == [(n, False)] * n_levels + [(n, True)] * n_levels


def test_fsm_highlights_the_observed_signature(synth):
    p = _Cells()
    p.feed(render_html(synth))
    head = [c for c in p.cells[1]]
    obs = [i for i, c in enumerate(head) if "obs" in c[1]]
    # columns wheel-major: fl r1 r2 r3, fr …, rl …; alarms on r2_fl and r1_rl
    assert obs == [1, 6]
    rows = {r[0][2]: r[1:] for r in p.cells[2:]}
    # R_rl is a candidate: its three rl cells are highlighted, the fl ones are not
    assert all("cand" in c[1] for c in rows["R"][6:9]) and not any("cand" in c[1] for c in rows["R"][0:3])
    assert rows["R"][6][2] == "1" and "on" in rows["R"][6][1]


def test_unavailable_residuals_are_said_and_not_drawn():
    d = synthetic_diagnosis(4000, speed=False, alarms=False, truth=False, seed=1)
    text = render_html(d)
    figs = figures(text)
    assert {k: len(v) for k, v in figs.items()} == expected_traces([], set(d.fsm.residuals))
    assert all(len(v) == 6 for v in figs.values())
    assert "r3_fl unavailable: no speed in the log" in text and 'id="verdict">HEALTHY<' in text
    assert "r3_fl" not in levels_doc(text)["levels"][0]["series"]


@pytest.fixture(scope="module")
def cli_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("html") / "bias"
    r = CliRunner().invoke(main, ["diagnose", str(SAMPLES / "current_bias_rl.csv.gz"), "-o", str(out),
                                  "--no-report", "--html", "--exit-zero"], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    return out


def test_diagnose_html_writes_report_html_beside_the_tables(cli_out, tmp_path):
    assert (cli_out / HTML_FILE).stat().st_size > 4_000_000
    assert not (cli_out / "report.pdf").exists()
    assert not [p for p in cli_out.iterdir() if p.name.startswith(".")]  # no staging left
    s = json.loads((cli_out / "summary.json").read_text())
    text = (cli_out / HTML_FILE).read_text(encoding="utf-8")
    assert f'id="verdict">{s["verdict"].upper()}<' in text
    assert "current_rl" in text  # the truth's fault and the candidates name it


def test_diagnose_without_html_removes_a_stale_report_html(tmp_path):
    src = SAMPLES / "normal.csv.gz"
    out = tmp_path / "o"
    for extra in (["--html"], []):
        r = CliRunner().invoke(main, ["diagnose", str(src), "-o", str(out), "--no-report", "--exit-zero", *extra])
        assert r.exit_code == 0, r.output
        assert (out / HTML_FILE).exists() == bool(extra)


@pytest.mark.slow
def test_diagnose_html_in_a_subprocess(tmp_path):
    """A real process reading the log in blocks (``BGFDI_STREAM=1``) writes the page that the
    whole log gives."""
    import os

    out = tmp_path / "o"
    p = subprocess.run([sys.executable, "-m", "bgfdi_cli", "diagnose", str(SAMPLES / "puncture_rl.csv.gz"),
                        "-o", str(out), "--no-report", "--html", "--exit-zero"],
                       capture_output=True, text=True, timeout=300, env={**os.environ, "BGFDI_STREAM": "1"})
    assert p.returncode == 0, p.stderr
    text = (out / HTML_FILE).read_text(encoding="utf-8")
    assert 'bgfdiZoom.plot("bgfdi-wheel-rl"' in text and text.endswith("</body></html>\n")
    whole = tmp_path / "whole"
    r = CliRunner().invoke(main, ["-q", "diagnose", str(SAMPLES / "puncture_rl.csv.gz"), "-o", str(whole),
                                  "--no-report", "--html", "--exit-zero"], env={"BGFDI_STREAM": "0"})
    assert r.exit_code == 0, r.output
    assert (whole / HTML_FILE).read_text(encoding="utf-8") == text


# -- the page in a real browser ----------------------------------------------------------------

def _browser_or_skip():
    from _support import browser

    if browser.chromium_path() is None:
        pytest.skip(browser.INSTALL_HINT)
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        pytest.skip("playwright (a dev dependency) is not installed: pip install -e '.[dev]'")
    return browser


@pytest.mark.slow
def test_page_in_headless_chromium_draws_and_zooms(cli_out, synth):
    browser = _browser_or_skip()
    # a second page whose whole-log levels stop at 3 samples per bin: raw windows around the onsets
    write_html_report(synth, cli_out / "windows.html", level_budget=600_000)
    text = (cli_out / HTML_FILE).read_text(encoding="utf-8")
    figs = figures(text)
    alarms_csv = (cli_out / "alarms.csv").read_text().splitlines()[1:]
    alarms = [tuple(line.split(",")[:2]) for line in alarms_csv]
    first = min((line.split(",") for line in alarms_csv), key=lambda f: float(f[3]))
    wheel, onset = first[0], float(first[2])
    with browser.serve(cli_out) as url, browser.browser() as (_, ctx):
        page, visit = browser.open_page(ctx, url)
        page.goto(url + HTML_FILE, wait_until="commit")
        # opening draws the first screen's figure (fl, whose top shows under the summary) only
        first = page.wait_for_function(browser.FIRST_SCREEN_JS).json_value()
        assert first == ["bgfdi-wheel-fl"]
        page.wait_for_timeout(300)  # nothing else is drawn while the page is not scrolled
        assert page.evaluate("() => document.querySelectorAll('.plot-container').length") == 1
        # lazily drawn figures draw when scrolled to (the navigation link's jump): rr, and rl within
        # half a viewport above it; not fr, a whole figure further up
        page.evaluate("() => document.getElementById('wheel-rr').scrollIntoView()")
        page.wait_for_function("() => 'bgfdi-wheel-rr' in window.bgfdiDrawn")
        page.wait_for_timeout(300)
        drawn = page.evaluate("() => Object.keys(window.bgfdiDrawn)")
        assert "bgfdi-wheel-rr" in drawn and "bgfdi-wheel-fr" not in drawn
        traces = browser.draw_all(page)
        assert page.evaluate("() => document.querySelectorAll('.plot-container').length") == 4
        assert traces == {k: len(v) for k, v in figs.items()}
        assert sum(traces.values()) == sum(expected_traces(alarms, {f"{rk}_{w}" for w in WHEELS
                                                                     for rk in RES}).values())
        gd = f"bgfdi-wheel-{wheel}"
        state = f"() => {{ const g = document.getElementById('{gd}'); return [g.dataset.level, +g.dataset.k, " \
                "g.data.find(t => t.meta.role === 'r').x.length]; }"
        level0, k0, _ = page.evaluate(state)  # x is still plotly's {dtype, bdata} document here
        r_trace = next(t for t in figs[gd] if t["meta"]["role"] == "r")
        n0 = decode(r_trace["x"]["bdata"], "f8").size
        assert level0 == "level 0" and k0 > 1
        # zoom on 2 s around the first onset: a finer level is swapped in
        page.evaluate(f"() => Plotly.relayout('{gd}', {{'xaxis.range': [{onset - 1.0}, {onset + 1.0}]}})")
        page.wait_for_function(f"() => document.getElementById('{gd}').dataset.level !== 'level 0'")
        level, k, n = page.evaluate(state)
        assert k < k0 and level != "level 0"
        xs = page.evaluate(f"() => Array.from(document.getElementById('{gd}').data"
                           ".find(t => t.meta.role === 'r').x.slice(0, 1))")
        assert onset - 4.0 <= xs[0] <= onset - 1.0
        # back to the whole log
        page.evaluate(f"() => Plotly.relayout('{gd}', {{'xaxis.autorange': true}})")
        page.wait_for_function(f"() => document.getElementById('{gd}').dataset.level === 'level 0'")
        assert page.evaluate(state) == [level0, k0, n0]
        assert visit.console_errors == [] and visit.page_errors == [] and visit.outside == []

        page, visit = browser.open_page(ctx, url)
        page.goto(url + "windows.html", wait_until="commit")
        browser.draw_all(page)
        gd = "bgfdi-wheel-rl"
        page.evaluate(f"() => Plotly.relayout('{gd}', {{'xaxis.range': [59.5, 60.5]}})")  # the truth onset: 60 s
        page.wait_for_function(f"() => document.getElementById('{gd}').dataset.level.startsWith('raw window')")
        x, y = page.evaluate(f"() => {{ const t = document.getElementById('{gd}').data"
                             ".find(t => t.meta.role === 'r'); return [Array.from(t.x), Array.from(t.y)]; }")
        i0 = int(np.searchsorted(synth.time, x[0]))
        np.testing.assert_array_equal(x, synth.time[i0:i0 + len(x)])  # every sample, as diagnosed
        np.testing.assert_array_equal(np.float32(y), synth.residuals[i0:i0 + len(x), 0, 2].astype(np.float32))
        assert x[0] < 59.5 and x[-1] > 60.5
        assert visit.console_errors == [] and visit.page_errors == [] and visit.outside == []


@pytest.mark.parametrize("name", sorted(_bundle.BUNDLES))
def test_the_inlined_bundle_is_the_pinned_one(monkeypatch, tmp_path, name):
    """Each kept plotly.js is the pinned file (sha256), and a changed one is refused, naming it."""
    import dataclasses
    import hashlib

    b = _bundle.BUNDLES[name]
    assert hashlib.sha256(b.path.read_bytes()).hexdigest() == b.sha256
    assert b.path.read_text(encoding="utf-8").startswith(f"/**\n* plotly.js ({name} - minified) v{_bundle.VERSION}")
    assert (b.path.parent / "LICENSE").read_text(encoding="utf-8").startswith("MIT License")
    bad = tmp_path / b.path.name
    bad.write_bytes(b.path.read_bytes() + b"\n")
    monkeypatch.setitem(_bundle.BUNDLES, name, dataclasses.replace(b, path=bad))
    _bundle.plotly_bundle.cache_clear()
    try:
        with pytest.raises(RuntimeError, match=f"{b.path.name}: sha256 .* expected"):
            _bundle.plotly_bundle(name)
    finally:
        _bundle.plotly_bundle.cache_clear()

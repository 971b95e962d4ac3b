"""``bgfdi evaluate --html``: the campaign's report.html against cases.csv and metrics.json,
deterministic, and the page in a real headless Chromium (tests/_support/browser.py)."""

from __future__ import annotations

import csv
import json
import re
from html.parser import HTMLParser
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from bgfdi_cli.cli import main
from bgfdi_cli.report.html import HTML_FILE, render_campaign_html

NORMAL = Path(__file__).resolve().parents[1] / "sample_logs" / "normal.csv.gz"
CATALOGUE = """name = "html"
onsets = [50.0]

[[fault]]
target = "current"
wheel = "fr"
kind = "bias"
magnitudes = [0.5, 3.0]

[[fault]]
target = "rho"
wheel = "rl"
value = -0.02
"""


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    d = tmp_path_factory.mktemp("evhtml")
    (d / "cat.toml").write_text(CATALOGUE, encoding="utf-8")
    res = CliRunner().invoke(main, ["evaluate", str(NORMAL), "--catalogue", str(d / "cat.toml"), "-o", str(d / "out"),
                                    "--no-report", "--html", "--sweep", "--sweep-steps", "1"])
    assert res.exit_code == 0, res.stderr
    return d / "out"


def figures(text: str) -> dict[str, list[dict]]:
    return {m.group(1): json.loads(m.group(2))
            for m in re.finditer(r'bgfdiPlot\("(bgfdi-eval-\w+)", (\[.*?\]), \{', text, re.S)}


class _Table(HTMLParser):
    """Rows of text cells of the table with a given id."""

    def __init__(self, table_id: str) -> None:
        super().__init__()
        self.id, self.inside, self.rows, self.cell = table_id, False, [], None

    def handle_starttag(self, tag, attrs):
        if tag == "table" and dict(attrs).get("id") == self.id:
            self.inside = True
        elif self.inside and tag == "tr":
            self.rows.append([])
        elif self.inside and tag in ("td", "th"):
            self.cell = ""

    def handle_endtag(self, tag):
        if tag == "table":
            self.inside = False
        elif self.inside and tag in ("td", "th") and self.cell is not None:
            self.rows[-1].append(self.cell)
            self.cell = None

    def handle_data(self, data):
        if self.cell is not None:
            self.cell += data


def table(text: str, table_id: str) -> list[list[str]]:
    p = _Table(table_id)
    p.feed(text)
    return p.rows


def test_report_html_says_what_the_campaign_files_say(campaign):
    text = (campaign / HTML_FILE).read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>") and "<script src=" not in text  # nothing fetched
    with (campaign / "cases.csv").open(encoding="utf-8") as f:
        cases = list(csv.DictReader(f))
    metrics = json.loads((campaign / "metrics.json").read_text(encoding="utf-8"))
    figs = figures(text)
    # detection against magnitude: per class, the share detected at each magnitude, cases and probes
    mag = {t["name"]: t for t in figs["bgfdi-eval-magnitude"]}
    assert set(mag) == {"current_fr:bias", "rho_rl"}
    probes = {(name, p["magnitude"]): (p["detected"], p["cases"]) for name, s in metrics["sweep"].items()
              for p in s["probes"]}
    for name, t in mag.items():
        want = {}
        for r in cases:
            if r["fault_class"] == name:
                d, n = want.get(abs(float(r["magnitude"])), (0, 0))
                want[abs(float(r["magnitude"]))] = (d + (r["detected"] == "true"), n + 1)
        for (pname, m), (d, n) in probes.items():
            if pname == name:
                d0, n0 = want.get(abs(m), (0, 0))
                want[abs(m)] = (d0 + d, n0 + n)
        assert t["x"] == sorted(want) and t["y"] == [want[x][0] / want[x][1] for x in sorted(want)]
    assert mag["current_fr:bias"]["y"][0] == 0.0 and mag["current_fr:bias"]["y"][-1] == 1.0  # 0.5 A missed
    # delays: one box per class that detected, every detected case a point
    boxes = {t["name"]: t["x"] for t in figs["bgfdi-eval-delays"]}
    assert boxes == {c: [float(r["delay_s"]) for r in cases if r["fault_class"] == c and r["detected"] == "true"]
                     for c in ("current_fr:bias", "rho_rl")}
    # the confusion table: metrics.json's counts
    rows = table(text, "confusion-table")
    cols = rows[0][1:]
    got = {r[0]: {c: int(v) for c, v in zip(cols, r[1:], strict=True) if v} for r in rows[1:]}
    assert got == metrics["metrics"]["confusion"]
    # the failed case: the 0.5 A bias, missed
    failed = table(text, "failed")
    assert [r[:2] for r in failed[1:]] == [["missed", "current_fr:bias"]]
    assert [r[0] for r in table(text, "classes")[1:]] == list(metrics["metrics"]["classes"])


def test_report_html_is_deterministic_and_made_from_the_files(campaign):
    rows = pq.read_table(campaign / "cases.parquet").to_pylist()
    doc = json.loads((campaign / "metrics.json").read_text(encoding="utf-8"))
    assert render_campaign_html(rows, doc).encode("utf-8") == (campaign / HTML_FILE).read_bytes()


def test_without_html_a_stale_report_html_is_removed(campaign, tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / HTML_FILE).write_text("old", encoding="utf-8")
    res = CliRunner().invoke(main, ["evaluate", "--truth", str(NORMAL), "-o", str(out), "--no-report"])
    assert res.exit_code == 0, res.stderr
    assert not (out / HTML_FILE).exists()
    page = render_campaign_html([], json.loads((out / "metrics.json").read_text(encoding="utf-8")))
    assert "No fault was detected." in page and "bgfdiPlot(" not in page.split("</nav>")[1].split("<script")[0]


@pytest.mark.slow
def test_campaign_page_in_headless_chromium(campaign):
    from _support import browser

    if browser.chromium_path() is None:
        pytest.skip(browser.INSTALL_HINT)
    pytest.importorskip("playwright.sync_api")
    text = (campaign / HTML_FILE).read_text(encoding="utf-8")
    expected = {k: len(v) for k, v in figures(text).items()}
    with browser.serve(campaign) as url, browser.browser() as (_, ctx):
        page, visit = browser.open_page(ctx, url)
        page.goto(url + HTML_FILE, wait_until="commit")
        traces = page.wait_for_function(browser.TRACES_JS).json_value()
        assert traces == expected == {"bgfdi-eval-magnitude": 2, "bgfdi-eval-delays": 2}
        # the magnitude figure's log axis and the box plots were drawn (plotly's own elements)
        assert page.evaluate("() => document.getElementById('bgfdi-eval-magnitude')._fullLayout.xaxis.type") == "log"
        assert page.evaluate("() => document.querySelectorAll('#bgfdi-eval-delays .boxlayer .trace.boxes').length") == 2
        assert visit.console_errors == [] and visit.page_errors == [] and visit.outside == []

"""Benchmark of the HTML report on a 1,000,000-row diagnosis: file size, write time, and load
and zoom times in headless Chromium.

The Diagnosis is bench_report's (a 1000 s road drive at 1 kHz simulated and diagnosed by the
package, an R ramp on rl and a current bias on fl, with their ground truth). The report is
written in a fresh interpreter that unpickles it first (plotly's import is paid, as in one
``bgfdi diagnose --html`` run), best of 3 after the first. The page is served from 127.0.0.1
and opened in Debian's Chromium through Playwright (tests/_support/browser.py), three times:
the load time is the time from the start of navigation to the last wheel figure's first
drawing (its ``Plotly.newPlot`` promise, which resolves after ``plotly_afterplot``), with the
renderer's CPU time over the same load, and the first paint (the summary, shown before plotly.js
is parsed); the zoom time is a 2 s zoom around the first alarm
onset until the finer level is drawn. Without Chromium the browser rows are left out, saying so.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))  # the browser driver the tests use

from bench_report import N_ROWS, pickle_diagnosis  # noqa: E402

_CHILD = r"""
import json, pickle, time
with open({pkl!r}, "rb") as fh:
    d = pickle.load(fh)
t0, c0 = time.perf_counter(), time.process_time()
from bgfdi_cli.report.html import write_html_report
write_html_report(d, {out!r})
first, first_cpu = time.perf_counter() - t0, time.process_time() - c0
warm, warm_cpu = [], []
for _ in range(3):
    t1, c1 = time.perf_counter(), time.process_time()
    write_html_report(d, {out2!r})
    warm.append(time.perf_counter() - t1)
    warm_cpu.append(time.process_time() - c1)
onset = min(a.onset_s for a in d.alarms)
wheel = min(d.alarms, key=lambda a: a.onset_s).wheel
print(json.dumps({{"first": first, "first_cpu": first_cpu, "warm": min(warm), "warm_cpu": min(warm_cpu),
                  "onset": onset, "wheel": wheel}}))
"""


def _reference_page(folder: Path, full: bool = False) -> str:
    """A page with plotly.js inlined and nothing else: the reference of the load times — the
    bundle the reports inline (bgfdi_cli/report/html/_bundle.py), or (``full``) the full bundle
    shipped with the plotly package, which the reports inlined before."""
    if full:
        from plotly.offline import get_plotlyjs as js
    else:
        from bgfdi_cli.report.html._bundle import plotly_bundle as js
    name = "plotly-full-only.html" if full else "plotly-only.html"
    (folder / name).write_text(
        f"<!DOCTYPE html><html><head><script>{js()}</script></head><body>"
        "<script>window.bgfdiDrawn = {only: performance.now()};</script></body></html>", encoding="utf-8")
    return name


def browser_times(folder: Path, name: str, wheel: str, onset: float, repeat: int = 3) -> dict[str, float] | None:
    """Best of ``repeat``: load [ms] to the last figure drawn, renderer CPU [s] over the load,
    a 2 s zoom around ``onset`` [ms], the first contentful paint [ms], and the load and CPU of plotly.js alone (``ref_*``);
    None without Chromium."""
    from _support import browser

    if browser.chromium_path() is None:
        print(f"bench_html: no browser rows: {browser.INSTALL_HINT}", file=sys.stderr)
        return None
    gd = f"bgfdi-wheel-{wheel}"
    zoom_js = f"""() => new Promise(resolve => {{
      const g = document.getElementById('{gd}'), t0 = performance.now();
      Plotly.relayout(g, {{'xaxis.range': [{onset - 1.0}, {onset + 1.0}]}}).then(() => {{
        const wait = () => g.dataset.level !== 'level 0' ? resolve(performance.now() - t0) : setTimeout(wait, 5);
        wait();
      }});
    }})"""
    best = {k: float("inf") for k in ("paint_ms", "first_ms", "load_ms", "load_cpu_s", "zoom_ms", "ref_ms",
                                      "ref_cpu_s", "full_ms", "full_cpu_s")}
    refs = {"ref": _reference_page(folder), "full": _reference_page(folder, full=True)}
    with browser.serve(folder) as url, browser.browser() as (b, ctx):
        for _ in range(repeat):
            for key, ref in refs.items():
                page, _visit = browser.open_page(ctx, url)
                cpu0 = browser.renderer_cpu_s(b)
                page.goto(url + ref, wait_until="commit")
                page.wait_for_function("() => document.readyState === 'complete'")
                best[f"{key}_cpu_s"] = min(best[f"{key}_cpu_s"], browser.renderer_cpu_s(b) - cpu0)
                best[f"{key}_ms"] = min(best[f"{key}_ms"], page.evaluate("() => window.bgfdiDrawn.only"))
                page.close()
            page, visit = browser.open_page(ctx, url)
            cpu0 = browser.renderer_cpu_s(b)
            page.goto(url + name, wait_until="commit")
            page.wait_for_function(browser.TRACES_JS)
            cpu = browser.renderer_cpu_s(b) - cpu0
            load = page.evaluate("() => Math.max(...Object.values(window.bgfdiDrawn))")
            first = page.evaluate("() => Math.min(...Object.values(window.bgfdiDrawn))")
            paint = page.evaluate("() => performance.getEntriesByName('first-contentful-paint')[0].startTime")
            zoom = page.evaluate(zoom_js)
            if visit.console_errors or visit.page_errors or visit.outside:
                raise RuntimeError(f"the page reported errors: {visit}")
            best.update({"paint_ms": min(best["paint_ms"], paint), "load_ms": min(best["load_ms"], load),
                         "first_ms": min(best["first_ms"], first),
                         "load_cpu_s": min(best["load_cpu_s"], cpu), "zoom_ms": min(best["zoom_ms"], zoom)})
            page.close()
    return best


def run(workdir: Path) -> list[tuple[str, float, str]]:
    """Size, write time and browser times of the HTML report of a 1M-row Diagnosis."""
    pkl = workdir / "diagnosis.pickle"
    pickle_diagnosis(pkl)
    out, out2 = workdir / "a" / "report.html", workdir / "b" / "report.html"
    code = _CHILD.format(pkl=str(pkl), out=str(out), out2=str(out2))
    proc = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, cwd=workdir)
    m = json.loads(proc.stdout.strip().splitlines()[-1])
    same = out.read_bytes() == out2.read_bytes()
    rows = [
        (f"html: report.html of {N_ROWS:,} rows [MB]", out.stat().st_size / 1e6,
         "plotly.js cartesian bundle inlined (1.5 MB) + overview + finer levels + raw windows"),
        ("html: write incl. plotly import [s]", m["first"], "one `diagnose --html` run"),
        ("html: same, CPU time [s]", m["first_cpu"], "less sensitive to other load"),
        ("html: write, warm [s]", m["warm"], "best of 3"),
        ("html: same, CPU time [s]", m["warm_cpu"], "best of 3"),
        ("html: byte-identical on rewrite (1 = yes)", float(same), "deterministic page"),
    ]
    t0 = time.perf_counter()
    b = browser_times(out.parent, out.name, m["wheel"], m["onset"])
    if b is not None:
        rows += [
            ("html: load in Chromium, first paint (the summary) [s]", b["paint_ms"] / 1e3, "best of 3, headless"),
            ("html: load in Chromium, to the first figure drawn [s]", b["first_ms"] / 1e3, "best of 3, headless"),
            ("html: load in Chromium, to the last figure drawn [s]", b["load_ms"] / 1e3, "best of 3, headless"),
            ("html: renderer CPU time over that load [s]", b["load_cpu_s"], "best of 3"),
            ("html: reference, plotly.js alone: load [s]", b["ref_ms"] / 1e3, "a page with only the library"),
            ("html: reference, plotly.js alone: renderer CPU [s]", b["ref_cpu_s"], "best of 3"),
            ("html: load CPU / plotly.js alone", b["load_cpu_s"] / b["ref_cpu_s"],
             "what the report adds to parsing the library"),
            ("html: the full plotly.js bundle alone: load [s]", b["full_ms"] / 1e3,
             "4.7 MB, shipped with the plotly package"),
            ("html: the full plotly.js bundle alone: renderer CPU [s]", b["full_cpu_s"], "best of 3"),
            ("html: 2 s zoom at the first onset, finer level drawn [s]", b["zoom_ms"] / 1e3,
             "first zoom: parses the levels document"),
            ("html: browser part of this benchmark [s]", time.perf_counter() - t0, "3 loads and zooms"),
        ]
    return rows


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory(prefix="bgfdi-bench-") as tmp:
        for row in run(Path(tmp)):
            print(f"{row[0]:<55s} {row[1]:>10.3f}   {row[2]}")

"""Benchmark of the HTML report on a 1,000,000-row diagnosis: file size, write time, and load
and zoom times in headless Chromium.

The Diagnosis is bench_report's (a 1000 s road drive at 1 kHz simulated and diagnosed by the
package, an R ramp on rl and a current bias on fl, with their ground truth). The report is
written in a fresh interpreter that unpickles it first (plotly's import is paid, as in one
``bgfdi diagnose --html`` run), best of 3 after the first. The page is served from 127.0.0.1
and opened in Debian's Chromium through Playwright (tests/_support/browser.py) in a 1400×900
view, three times, each load traced (Chromium's DevTools protocol, the page's User Timing marks):

* **first screen drawn** — what "opens" means: the summary painted and every figure that
  intersects the view when the page opens drawn (the fl figure, whose top shows under the
  summary), its ``Plotly.newPlot`` promise resolved (after ``plotly_afterplot``);
* **all figures drawn** — then every figure scrolled into view in turn (the page draws a figure
  only when it comes near the view), to the last one drawn;

each as wall time from the start of navigation and as the page's main-thread CPU time from the
mark in its head (the trace's thread clock): on this shared 2-core machine the wall time mostly
measures the other jobs, the CPU time what a free core needs. Also the first paint (the
summary), the renderer processes' CPU over the load, the main-thread CPU of each plotly.js bundle
alone on a page, and a 2 s zoom around the first alarm onset until the finer level is drawn.
Without Chromium the browser rows are left out, saying so.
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


def _reference_page(folder: Path, bundle: str) -> str:
    """A page with plotly.js inlined and nothing else, between two User Timing marks: the
    reference of the load times — the bundle the diagnosis report inlines (``basic``) or the one
    it inlined before (``cartesian``, still the campaign page's; bgfdi_cli/report/html/_bundle.py)."""
    from bgfdi_cli.report.html._bundle import plotly_bundle

    name = f"plotly-{bundle}-only.html"
    (folder / name).write_text(
        '<!DOCTYPE html><html><head><script>performance.mark("bgfdi-start");</script>'
        f"<script>{plotly_bundle(bundle)}</script></head><body>"
        '<script>performance.mark("bgfdi-first-screen"); window.bgfdiFirstScreen = performance.now();</script>'
        "</body></html>", encoding="utf-8")
    return name


def _marks(events: list[dict]) -> dict[str, tuple[float, float]]:
    """{name: (wall [ms], main-thread CPU [ms])} of the page's User Timing marks, from the
    ``bgfdi-start`` mark (the trace's instant events carry the thread's CPU clock, ``tts``)."""
    marks = {e["name"]: e for e in events if e.get("cat") == "blink.user_timing" and e.get("ph") == "I"
             and "tts" in e}
    s = marks["bgfdi-start"]
    return {k: ((e["ts"] - s["ts"]) / 1e3, (e["tts"] - s["tts"]) / 1e3) for k, e in marks.items()}


def load_times(b, ctx, url: str, name: str, zoom_js: str | None = None) -> dict[str, float]:
    """One load of ``url + name`` traced: wall [ms] from the start of navigation and main-thread
    CPU [ms] from the ``bgfdi-start`` mark in the head, to the first screen drawn (the text and
    every figure that intersects the 1400×900 viewport when the page opens) and, every figure
    then scrolled into view in turn, to the last figure drawn; the renderer processes' CPU [s]
    over both; the first contentful paint [ms]; the zoom of ``zoom_js`` [ms]."""
    from _support import browser

    page, visit = browser.open_page(ctx, url)
    cdp = ctx.new_cdp_session(page)
    events: list[dict] = []
    done: list[int] = []
    cdp.on("Tracing.dataCollected", lambda p: events.extend(p["value"]))
    cdp.on("Tracing.tracingComplete", lambda p: done.append(1))
    cdp.send("Tracing.start", {"traceConfig": {"includedCategories": ["blink.user_timing"]},
                               "transferMode": "ReportEvents"})
    cpu0 = browser.renderer_cpu_s(b)
    page.goto(url + name, wait_until="commit")
    page.wait_for_function("() => document.readyState === 'complete' && window.bgfdiFirstScreen !== undefined")
    out = {"first_screen_ms": page.evaluate("() => window.bgfdiFirstScreen")}
    paint = page.evaluate("() => performance.getEntriesByName('first-contentful-paint').map(e => e.startTime)")
    if paint:  # a page with text (not the references)
        out["paint_ms"] = paint[0]
    if page.evaluate("() => document.querySelectorAll('.plotly-graph-div').length"):
        browser.draw_all(page)
        out["all_ms"] = page.evaluate("() => Math.max(...Object.values(window.bgfdiDrawn))")
    out["renderer_cpu_s"] = browser.renderer_cpu_s(b) - cpu0
    if zoom_js is not None:
        out["zoom_ms"] = page.evaluate(zoom_js)
    cdp.send("Tracing.end")
    while not done:
        page.wait_for_timeout(20)
    marks = _marks(events)
    out["first_screen_cpu_ms"] = marks["bgfdi-first-screen"][1]
    drawn = [v[1] for k, v in marks.items() if k.startswith("bgfdi-drawn:")]
    if drawn:
        out["all_cpu_ms"] = max(drawn)
    if visit.console_errors or visit.page_errors or visit.outside:
        raise RuntimeError(f"{name}: the page reported errors: {visit}")
    page.close()
    return out


def browser_times(folder: Path, name: str, wheel: str, onset: float, repeat: int = 3) -> dict[str, float] | None:
    """Best of ``repeat`` of each of :func:`load_times`' numbers for the report ``name`` in
    ``folder`` (``zoom_ms``: a 2 s zoom around ``onset`` on ``wheel``'s figure until the finer
    level is drawn), and of the reference pages' (``basic_*``, ``cartesian_*``); None without
    Chromium."""
    from _support import browser

    if browser.chromium_path() is None:
        print(f"bench_html: no browser rows: {browser.INSTALL_HINT}", file=sys.stderr)
        return None
    gd = f"bgfdi-wheel-{wheel}"
    zoom_js = f"""() => new Promise(resolve => {{
      const g = document.getElementById('{gd}');
      g.scrollIntoView();
      const t0 = performance.now();
      Plotly.relayout(g, {{'xaxis.range': [{onset - 1.0}, {onset + 1.0}]}}).then(() => {{
        const wait = () => g.dataset.level !== 'level 0' ? resolve(performance.now() - t0) : setTimeout(wait, 5);
        wait();
      }});
    }})"""
    best: dict[str, float] = {}
    refs = {key: _reference_page(folder, key) for key in ("basic", "cartesian")}
    with browser.serve(folder) as url, browser.browser() as (b, ctx):
        for _ in range(repeat):
            runs = {"": load_times(b, ctx, url, name, zoom_js)}
            runs.update({f"{key}_": load_times(b, ctx, url, ref) for key, ref in refs.items()})
            for prefix, r in runs.items():
                for k, v in r.items():
                    best[prefix + k] = min(best.get(prefix + k, float("inf")), v)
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
         "plotly.js basic bundle inlined (1.2 MB) + overview + finer levels + raw windows"),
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
            ("html: Chromium, first paint (the summary) [s]", b["paint_ms"] / 1e3, "best of 3, headless"),
            ("html: Chromium, first screen drawn [s]", b["first_screen_ms"] / 1e3,
             "the text and the figure(s) in the 1400×900 view, wall from navigation"),
            ("html: same, main-thread CPU [s]", b["first_screen_cpu_ms"] / 1e3,
             "from the head's mark: what an idle core needs"),
            ("html: Chromium, all figures drawn [s]", b["all_ms"] / 1e3,
             "each scrolled into view after the first screen (drawn only when near the view)"),
            ("html: same, main-thread CPU [s]", b["all_cpu_ms"] / 1e3, "best of 3"),
            ("html: renderer processes' CPU over that load [s]", b["renderer_cpu_s"], "all threads, best of 3"),
            ("html: plotly.js basic bundle alone: main-thread CPU [s]", b["basic_first_screen_cpu_ms"] / 1e3,
             "the bundle the diagnosis report inlines, on a page of its own"),
            ("html: plotly.js cartesian bundle alone: main-thread CPU [s]",
             b["cartesian_first_screen_cpu_ms"] / 1e3, "the bundle it inlined before"),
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

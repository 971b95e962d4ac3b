"""A real headless browser for the HTML report: the system's Chromium driven by Playwright.

Never ``playwright install``: the browser is Debian's ``chromium`` package (``.ci/run`` installs
it when apt is there). Pages are served from a folder by an HTTP server on 127.0.0.1 started
here; every request to another host is refused and recorded, so a page that loads anything from
outside shows it.
"""

from __future__ import annotations

import contextlib
import functools
import os
import shutil
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

CHROMIUM = "/usr/bin/chromium"
INSTALL_HINT = ("Chromium not found: install Debian's package (apt-get install -y chromium) "
                "or point BGFDI_CHROMIUM to a Chromium binary; `bash .ci/run` installs it")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def chromium_path() -> str | None:
    """The Chromium binary: ``$BGFDI_CHROMIUM``, else /usr/bin/chromium, else ``chromium`` on PATH."""
    env = os.environ.get("BGFDI_CHROMIUM")
    if env:
        return env if Path(env).exists() else None
    if Path(CHROMIUM).exists():
        return CHROMIUM
    return shutil.which("chromium")


class _Quiet(SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - the base class's name
        pass


@contextlib.contextmanager
def serve(folder: Path) -> Iterator[str]:
    """An HTTP server for ``folder`` on 127.0.0.1 (a free port); yields its base URL."""
    server = ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(_Quiet, directory=str(folder)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=5)


@dataclass
class Visit:
    """What happened while a page was open: console errors, page errors, outside requests."""

    console_errors: list[str] = field(default_factory=list)
    page_errors: list[str] = field(default_factory=list)
    outside: list[str] = field(default_factory=list)


@contextlib.contextmanager
def browser(width: int = 1400, height: int = 900) -> Iterator[tuple[Any, Any]]:
    """(browser, context): the system Chromium launched by Playwright (which gives it a fresh
    temporary profile folder, removed on close) and a new context of that viewport."""
    from playwright.sync_api import sync_playwright

    exe = chromium_path()
    if exe is None:
        raise RuntimeError(INSTALL_HINT)
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=exe, args=ARGS, headless=True)
        try:
            yield b, b.new_context(viewport={"width": width, "height": height})
        finally:
            b.close()


def renderer_cpu_s(b: Any) -> float:
    """CPU time [s] of the browser's renderer processes so far (Chromium's process info)."""
    session = b.new_browser_cdp_session()
    try:
        info = session.send("SystemInfo.getProcessInfo")
    finally:
        session.detach()
    return sum(p["cpuTime"] for p in info["processInfo"] if p["type"] == "renderer")


def open_page(ctx: Any, url: str) -> tuple[Any, Visit]:
    """A new page of ``ctx`` watching console errors and refusing requests to other hosts (not
    loaded yet: call ``page.goto(url)``)."""
    visit = Visit()
    page = ctx.new_page()
    page.set_default_timeout(180_000)  # a shared, loaded machine: Chromium parses plotly.js slowly there
    page.on("console", lambda m: visit.console_errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: visit.page_errors.append(str(e)))
    local = url.split("/")[2]

    def route(r: Any) -> None:
        if r.request.url.split("/")[2] == local:
            r.continue_()
        else:
            visit.outside.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    return page, visit


#: JavaScript: once the page is parsed and every figure drawn, {id: traces} of the plotly figures, else null
TRACES_JS = """() => {
  if (document.readyState !== 'complete') return null;
  const divs = Array.from(document.querySelectorAll('.plotly-graph-div'));
  const drawn = window.bgfdiDrawn || {};
  if (!divs.length || divs.some(d => !(d.id in drawn))) return null;
  return Object.fromEntries(divs.map(d => [d.id, d.data.length]));
}"""


#: JavaScript: once the page is parsed and its first screen drawn (``window.bgfdiFirstScreen``, set
#: by the page's plotting queue), the ids of the figures drawn so far, in page order, else null
FIRST_SCREEN_JS = """() => {
  if (document.readyState !== 'complete' || window.bgfdiFirstScreen === undefined) return null;
  const drawn = window.bgfdiDrawn || {};
  return Array.from(document.querySelectorAll('.plotly-graph-div')).map(d => d.id).filter(id => id in drawn);
}"""


def draw_all(page: Any) -> dict[str, int]:
    """Scroll every figure of ``page`` into view in page order, each waited for until drawn (the
    diagnosis report draws a figure only when it comes near the viewport); returns ``TRACES_JS``'s
    {id: traces}."""
    ids = page.evaluate("() => Array.from(document.querySelectorAll('.plotly-graph-div')).map(d => d.id)")
    for fid in ids:
        page.evaluate(f"() => document.getElementById('{fid}').scrollIntoView()")
        page.wait_for_function(f"() => '{fid}' in (window.bgfdiDrawn || {{}})")
    return page.wait_for_function(TRACES_JS).json_value()

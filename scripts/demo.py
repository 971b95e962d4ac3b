"""`make demo`: identify on the shipped calibration logs, diagnose every shipped scenario, print a table.

Steps (each one a call of the real ``bgfdi`` command, as a user would type it):

1. ``bgfdi identify sample_logs/lift*.csv.gz --road sample_logs/road_calibration.csv.gz
   -o out/demo/params.toml``;
2. for every scenario in ``configs/scenarios/`` the shipped log made from it (found through its
   ground truth's ``simulation.scenario_file``): ``bgfdi diagnose LOG -p out/demo/params.toml
   -o out/demo/<scenario>/ --json``;
3. the what-if: each fault scenario injected into the healthy ``normal`` log with ``bgfdi inject
   --trajectory-plot … --diagnose …`` into ``out/demo/what-if/<scenario>/``.

Prints one table (scenario, verdict, first alarm, fault onset from the ground truth, residuals
alarmed, most likely fault(s), candidates) per part. Exits 0 when the demo ran, even though faulty scenarios exit 1;
exits 2 when a step failed. ``BGFDI_DEMO_OUT`` names another output folder than ``out/demo``
(the tests run the demo into a temporary one). ``--no-report``: no report.pdf and no trajectory
plot (the same tables, sooner; ``scripts/demo_table.py`` quotes them in the README).

    python scripts/demo.py [--no-report]
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LOGS = ROOT / "sample_logs"
SCENARIOS = ROOT / "configs" / "scenarios"
OUT = Path(os.environ.get("BGFDI_DEMO_OUT") or ROOT / "out" / "demo")


def _shown(path: Path) -> str:
    """``path`` relative to the checkout when it is inside it."""
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def bgfdi(*args: str) -> subprocess.CompletedProcess[str]:
    """Run the installed ``bgfdi`` command (the venv's script, or ``python -m bgfdi_cli``)."""
    exe = Path(sys.executable).with_name("bgfdi")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "bgfdi_cli"]
    print("$ bgfdi " + " ".join(_shown(Path(a)) if a.startswith(str(ROOT)) else a for a in args), flush=True)
    return subprocess.run([*cmd, *args], capture_output=True, text=True, cwd=ROOT)


def _fail(step: str, cp: subprocess.CompletedProcess[str]) -> int:
    print(f"demo: {step} failed (exit {cp.returncode}):\n{cp.stderr.strip()}", file=sys.stderr)
    return 2


def scenario_logs() -> list[tuple[str, Path, dict]]:
    """(scenario name, shipped CSV log, its ground truth) for every scenario file that has a log."""
    by_file: dict[str, tuple[Path, dict]] = {}
    for truth in sorted(LOGS.glob("*.truth.json")):
        doc = json.loads(truth.read_text(encoding="utf-8"))
        sf = (doc.get("simulation") or {}).get("scenario_file")
        log = truth.with_name(truth.name.removesuffix(".truth.json") + ".csv.gz")
        if sf and log.exists():
            by_file[Path(sf).name] = (log, doc)
    out = []
    for sc in sorted(SCENARIOS.glob("*.toml")):
        if sc.name in by_file:
            out.append((sc.stem, *by_file[sc.name]))
        else:
            print(f"demo: no shipped log for {sc.name} (run `make sample-logs`)", file=sys.stderr)
    return out


def _onset(truth: dict) -> str:
    on = dict(truth.get("onsets_s") or {})
    for f in truth.get("faults") or []:  # injected logs carry the onsets in each fault
        if isinstance(f, dict) and f.get("name") and f.get("onset_s") is not None:
            on.setdefault(f["name"], f["onset_s"])
    return ", ".join(f"{k}@{v:g}" for k, v in sorted(on.items(), key=lambda kv: kv[1])) or "-"


def _table(rows: list[list[str]], head: list[str]) -> str:
    w = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)] if rows else [len(h) for h in head]
    fmt = "  ".join(f"{{:<{x}}}" for x in w)
    lines = [fmt.format(*head), fmt.format(*("-" * x for x in w))]
    lines += [fmt.format(*r) for r in rows]
    return "\n".join(line.rstrip() for line in lines)


def _row(name: str, res: dict, truth: dict) -> list[str]:
    fa = res.get("first_alarm_s")
    return [name, res.get("verdict") or "error", "-" if fa is None else f"{fa:.2f}", _onset(truth),
            " ".join(res.get("residuals") or []) or "-", " + ".join(res.get("most_likely") or []) or "-",
            ";".join(res.get("candidates") or []) or "-"]


def tables_text(rows: list[list[str]], whatif: list[list[str]], params: Path, normal_name: str | None) -> str:
    """The demo's two tables with their titles (what the README quotes)."""
    head = ["scenario", "verdict", "first alarm (s)", "fault onset (s)", "residuals alarmed", "most likely",
            "candidates"]
    parts = [f"Diagnosis of the shipped scenarios (parameters identified: {_shown(params)})", _table(rows, head)]
    if whatif:
        parts += ["", f"What-if: each scenario injected into {normal_name} (bgfdi inject --diagnose)",
                  _table(whatif, head)]
    return "\n".join(parts)


def main(argv: list[str] | None = None) -> int:
    no_report = "--no-report" in (sys.argv[1:] if argv is None else argv)
    if OUT.exists():
        shutil.rmtree(OUT)
    OUT.mkdir(parents=True)
    lifts = sorted(str(p) for p in LOGS.glob("lift*.csv.gz"))
    road = LOGS / "road_calibration.csv.gz"
    if not lifts or not road.exists():
        print("demo: sample_logs/ lacks the calibration logs (run `make sample-logs`)", file=sys.stderr)
        return 2
    params = OUT / "params.toml"
    cp = bgfdi("identify", *lifts, "--road", str(road), "-o", str(params))
    if cp.returncode != 0:
        return _fail("identify", cp)
    rows = []
    normal_log = None
    for name, log, truth in scenario_logs():
        if not truth.get("faults"):
            normal_log = log
        cp = bgfdi("diagnose", str(log), "-p", str(params), "-o", str(OUT / name), "--json",
                   *(["--no-report"] if no_report else []))
        if cp.returncode not in (0, 1):
            return _fail(f"diagnose {log.name}", cp)
        rows.append(_row(name, json.loads(cp.stdout)[0], truth))
    whatif = []
    if normal_log is not None:
        for sc in sorted(SCENARIOS.glob("*.toml")):
            wdir = OUT / "what-if" / sc.stem
            wdir.mkdir(parents=True, exist_ok=True)
            plot = [] if no_report else ["--trajectory-plot", str(wdir / "trajectory.pdf")]
            cp = bgfdi("inject", str(normal_log), "-s", str(sc), "-p", str(params), "-o", str(wdir / "faulty.csv.gz"),
                       *plot, "--diagnose", str(wdir / "diagnosis"), "--no-report", "--json")
            if cp.returncode not in (0, 1):
                print(f"demo: inject {sc.name} failed (exit {cp.returncode}): {cp.stderr.strip()}", file=sys.stderr)
                continue
            found = json.loads(cp.stdout)["diagnosis"]
            truth_p = wdir / "faulty.truth.json"
            truth = json.loads(truth_p.read_text(encoding="utf-8")) if truth_p.exists() else {}
            res = {k: found[k] for k in ("verdict", "first_alarm_s", "residuals", "most_likely", "candidates")}
            whatif.append(_row(sc.stem, res, truth))
    print()
    print(tables_text(rows, whatif, params, None if normal_log is None else normal_log.name))
    print()
    print(f"outputs: {_shown(OUT)}/<scenario>/ (alarms.csv, alarms.parquet, residuals.parquet, summary.json"
          + ("" if no_report else ", report.pdf") + ")")
    if whatif and not no_report:
        print(f"trajectories: {_shown(OUT / 'what-if')}/<scenario>/trajectory.pdf")
    return 0


if __name__ == "__main__":
    sys.exit(main())

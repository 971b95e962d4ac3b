"""The field campaign: 20 simulated vehicles × the ``field`` drive, through ``bgfdi`` commands only.

For each vehicle k (``--vehicles``, default 20): every chain parameter (L, R, ke, Je, fe, K, Js,
fs) drawn uniformly within ±10 % of the reference (configs/robucar.toml; ``SeedSequence([seed,
k])``), written as ``vehicle.toml`` (``extend = "builtin:robucar"``). The vehicle's speed comes
from a 25 Hz source, on time for even k, 20 ms late for odd k (configs/drives/field.toml,
field-late.toml). Then, each a subprocess ``python -m bgfdi_cli``:

1. ``simulate`` a 30 s lift run, an 80 s road-calibration drive (profile ``calibration``, the
   vehicle's speed source) and a 26 s ``field`` drive (the 19.5 s profile: bends, wet and snow,
   regeneration to a standstill, reversing, restart; then 3 m/s held straight on snow), 200 Hz;
2. ``identify --config vehicle.toml lift --road road``;
3. ``evaluate --config … -p ident.toml`` of the field drive with configs/catalogues/field.toml
   (the healthy drive is the false-alarm case; onsets while cornering, braking, cruising);
4. ``inject`` the two-fault scenario configs/scenarios/two-faults-field.toml (two wheels at once)
   into the field drive, and ``evaluate --truth`` of the result;
5. for the first 5 vehicles, ``simulate`` the field drive again (its seed) with a puncture and an
   R ramp of the rear-left wheel in the plant itself, at each onset, and ``evaluate --truth`` of those: the same faults
   without the co-simulation (whose replay follows the logged drive through an estimated body force
   and yaw moment, but knows nothing of its surfaces).

The tables (Markdown) are written to OUT/field_campaign.md from the cases.csv files; with
``--readme`` they replace the block between ``<!-- field-campaign:begin -->`` and
``<!-- field-campaign:end -->`` in README.md, with ``--check`` the script exits 1 when that block
differs. ``--tables-only`` rebuilds the tables from OUT without running anything. Processor time
(this process's children) and wall time go to stderr and OUT/timing.json.

``--sweeps`` runs instead the minimal-detectable-fault sweeps on the reference vehicle (identified
from the shipped calibration logs): ``evaluate --sweep`` of the default catalogue on a 78 s
``cruise`` drive simulated on a dry road and the same drive on snow (``[[road]]``), tabled per FSM
target between ``<!-- sweep-road:begin -->`` and ``<!-- sweep-road:end -->``.

    nice -n 5 python scripts/field_campaign.py -o out/field [--readme | --check]
    nice -n 5 python scripts/field_campaign.py --sweeps -o out/sweep-road [--readme | --check]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import resource
import subprocess
import sys
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _readme_block import update  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
CATALOGUE = ROOT / "configs" / "catalogues" / "field.toml"
TWO_FAULTS = ROOT / "configs" / "scenarios" / "two-faults-field.toml"
DRIVES = {False: ROOT / "configs" / "drives" / "field.toml", True: ROOT / "configs" / "drives" / "field-late.toml"}
CHAIN = ("L", "R", "ke", "Je", "fe", "K", "Js", "fs")
RATE = "200"
FIELD_S = "26"
#: onset [s] → drive phase (configs/catalogues/field.toml says where each comes from)
PHASES = {4.0: "cornering", 9.0: "braking", 19.0: "cruising"}
#: fault kinds of the tables, in order: (class prefix, label, detection target [s] or None)
KINDS = (("R-ramp", "R ramp 0.0125 Ω/s", 5.0), ("fe-ramp", "fe ramp 1e-4 N·m·s/rad per s", 2.0),
         ("puncture", "puncture −2 cm", 0.25), ("current-bias", "current bias 3 A", 0.2),
         ("wheel-encoder-bias", "wheel-encoder bias 2 mrad", None),
         ("motor-encoder-bias", "motor-encoder bias 20 mrad", None),
         ("voltage-bias", "voltage bias 1 V", None), ("speed-bias", "speed bias 0.05 m/s", None))
BLOCKS = {"campaign": ("<!-- field-campaign:begin -->", "<!-- field-campaign:end -->"),
          "sweeps": ("<!-- sweep-road:begin -->", "<!-- sweep-road:end -->")}


def bgfdi(*args: str | Path) -> str:
    """Run ``python -m bgfdi_cli ARGS`` (quiet), return stdout; a failure stops the campaign."""
    env = {**os.environ, "SOURCE_DATE_EPOCH": "0"}
    cp = subprocess.run([sys.executable, "-m", "bgfdi_cli", *map(str, args), "-q"], capture_output=True,
                        text=True, cwd=ROOT, env=env)
    if cp.returncode not in (0, 1):  # 1: a gate or an alarm, not a failure here
        raise SystemExit(f"bgfdi {' '.join(map(str, args))} failed ({cp.returncode}): {cp.stderr.strip()}")
    return cp.stdout


# ---------------------------------------------------------------------------------------------
# the campaign


def vehicle_config(k: int, seed: int) -> str:
    """Vehicle k's configuration TOML: the reference with every chain parameter ±10 %."""
    ref = tomllib.loads((ROOT / "configs" / "robucar.toml").read_text(encoding="utf-8"))["chain"]
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, k])))
    factors = rng.uniform(0.9, 1.1, len(CHAIN))
    lines = ['extend = "builtin:robucar"', f'name = "field-{k:02d}"', "", "[chain]"]
    lines += [f"{key} = {float(f'{ref[key] * f:.6g}')!r}   # × {f:.4f}" for key, f in zip(CHAIN, factors, strict=True)]
    return "\n".join(lines) + "\n"


def speed_source(late: bool) -> str:
    """The [speed_source] table of the vehicle's drives (the road calibration's and the field drive's)."""
    doc = tomllib.loads(DRIVES[late].read_text(encoding="utf-8"))["speed_source"]
    return "\n".join(["[speed_source]", *(f"{k} = {v!r}" for k, v in sorted(doc.items()))]) + "\n"


def prepare(out: Path, k: int, seed: int) -> None:
    """Vehicle k's configuration, simulated logs and identified parameters (skipped when present)."""
    d = out / f"vehicle-{k:02d}"
    if (d / "ident.toml").exists():
        return
    d.mkdir(parents=True, exist_ok=True)
    late = k % 2 == 1
    (d / "vehicle.toml").write_text(vehicle_config(k, seed), encoding="utf-8")
    (d / "road.toml").write_text(f'name = "road-calibration"\ndescription = "Road calibration drive."\n\n'
                                 f"{speed_source(late)}", encoding="utf-8")
    cfg = ("--config", d / "vehicle.toml")
    base = 1000 * (k + 1)
    bgfdi("simulate", *cfg, "--drive", "lift", "--duration", "30", "--rate", RATE, "--seed", base + 1,
          "-o", d / "lift.csv.gz")
    bgfdi("simulate", *cfg, "--profile", "calibration", "--duration", "80", "--rate", RATE, "--seed", base + 2,
          "-s", d / "road.toml", "-o", d / "road.csv.gz")
    bgfdi("simulate", *cfg, "--profile", "field", "-s", DRIVES[late], "--duration", FIELD_S, "--rate", RATE,
          "--seed", base + 3, "-o", d / "field.csv.gz")
    bgfdi("identify", *cfg, d / "lift.csv.gz", "--road", d / "road.csv.gz", "-o", d / "ident.toml")


#: faults simulated in the plant itself (``simulate --fault``, the field drive's seed), scored with
#: ``evaluate --truth``: the same faults as injected, without the co-simulation's replay
#: vehicles (the first ones) whose faults are also simulated in the plant
PLANT_VEHICLES = 5
PLANT = (("puncture-rl", "rho:rl:step:start={t},value=-0.02"),
         ("R-ramp-rl", "R:rl:ramp:start={t},rate=0.0125,max=0.25"))


def evaluate(out: Path, k: int) -> None:
    """Vehicle k's campaigns: the catalogue on its field drive, the two-fault log scored."""
    d = out / f"vehicle-{k:02d}"
    cfg = ("--config", d / "vehicle.toml", "-p", d / "ident.toml")
    if not (d / "campaign" / "cases.csv").exists():
        bgfdi("evaluate", *cfg, d / "field.csv.gz", "--catalogue", CATALOGUE, "-o", d / "campaign", "-j", "2",
              "--no-report")
    if not (d / "two-faults" / "cases.csv").exists():
        if not (d / "two_faults.csv.gz").exists():
            bgfdi("inject", *cfg, d / "field.csv.gz", "-s", TWO_FAULTS, "-o", d / "two_faults.csv.gz")
        bgfdi("evaluate", *cfg, "--truth", d / "two_faults.csv.gz", "-o", d / "two-faults", "--no-report")
    if k < PLANT_VEHICLES and not (d / "plant" / "cases.csv").exists():
        late = k % 2 == 1
        logs = []
        for name, spec in PLANT:
            for t in PHASES:
                log = d / f"plant-{name}-{t:g}.csv.gz"
                if not log.exists():
                    bgfdi("simulate", "--config", d / "vehicle.toml", "--profile", "field", "-s", DRIVES[late],
                          "--duration", FIELD_S, "--rate", RATE, "--seed", 1000 * (k + 1) + 3,
                          "--fault", spec.format(t=t), "-o", log)
                logs.append(log)
        bgfdi("evaluate", *cfg, "--truth", *logs, "-o", d / "plant", "-j", "2", "--no-report")


def run_campaign(out: Path, n: int, seed: int) -> dict[str, float]:
    t0 = time.monotonic()
    with ThreadPoolExecutor(2) as pool:  # two single-process commands at a time
        list(pool.map(lambda k: prepare(out, k, seed), range(n)))
    t1 = time.monotonic()
    with ThreadPoolExecutor(2) as pool:  # two vehicles at a time, each evaluate on -j 2
        list(pool.map(lambda k: evaluate(out, k), range(n)))
    t2 = time.monotonic()
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return {"wall_prepare_s": round(t1 - t0, 1), "wall_evaluate_s": round(t2 - t1, 1),
            "wall_s": round(t2 - t0, 1), "cpu_s": round(ru.ru_utime + ru.ru_stime, 1),
            "load_average": [round(x, 2) for x in os.getloadavg()]}


# ---------------------------------------------------------------------------------------------
# tables


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _kind(cls: str) -> str:
    return next(p for p, _, _ in KINDS if cls == p or cls.startswith(p + "-"))


def _s(x: float) -> str:
    return f"{x:.2f}" if x < 10 else f"{x:.1f}"


def campaign_tables(out: Path, n: int) -> str:
    """The Markdown tables of the campaign in ``out`` (n vehicles)."""
    faulty: list[dict[str, str]] = []
    healthy = false = 0
    two: list[list[dict[str, str]]] = []
    for k in range(n):
        d = out / f"vehicle-{k:02d}"
        for r in _rows(d / "campaign" / "cases.csv"):
            false += int(r["false_alarms"])
            if r["fault_class"] == "healthy":
                healthy += 1
            else:
                faulty.append(r)
        two.append(_rows(d / "two-faults" / "cases.csv"))
    head = ["| fault | detected | delay max / p90 | target | ranked 1st: cornering / braking / cruising | all |"
            " \\|error\\| median / max | within ±20 % |", "|---|---|---|---|---|---|---|---|"]
    lines = list(head)
    for prefix, label, target in KINDS:
        rs = [r for r in faulty if _kind(r["fault_class"]) == prefix]
        det = [r for r in rs if r["detected"] == "true"]
        delays = np.array([float(r["delay_s"]) for r in det])
        first = [r for r in det if r["rank"] == "1"]
        by_phase = []
        for onset in PHASES:
            dp = [r for r in det if float(r["onset_s"]) == onset]
            by_phase.append(f"{sum(r['rank'] == '1' for r in dp)}/{len(dp)}")
        errs = np.array([abs(float(r["estimate_error"])) for r in first if r["estimate_error"]])
        delay = f"{_s(delays.max())} / {_s(float(np.percentile(delays, 90)))} s" if delays.size else "–"
        err = f"{100 * np.median(errs):.1f} % / {100 * errs.max():.1f} %" if errs.size else "–"
        within = f"{int(np.sum(errs <= 0.2))}/{errs.size}" if errs.size else "–"
        tgt = "–" if target is None else f"≤ {target:g} s"
        lines.append(f"| {label} | {len(det)}/{len(rs)} | {delay} | {tgt} | {' / '.join(by_phase)} | "
                     f"{len(first)}/{len(det)} ({100 * len(first) / max(len(det), 1):.0f} %) | {err} | {within} |")
    det = [r for r in faulty if r["detected"] == "true"]
    first = [r for r in det if r["rank"] == "1"]
    errs = np.array([abs(float(r["estimate_error"])) for r in first if r["estimate_error"]])
    lines.append(f"| **all** | {len(det)}/{len(faulty)} | | | | {len(first)}/{len(det)} "
                 f"({100 * len(first) / max(len(det), 1):.0f} %) | {100 * np.median(errs):.1f} % / "
                 f"{100 * errs.max():.1f} % | {int(np.sum(errs <= 0.2))}/{errs.size} |")
    lines.append("")
    lines.append("Detection delay max (p90) per drive phase, for the faults with a delay target:")
    lines.append("")
    lines.append("| fault | target | " + " | ".join(f"{p} ({t:g} s)" for t, p in PHASES.items()) + " |")
    lines.append("|---|---|" + "---|" * len(PHASES))
    for prefix, label, target in KINDS:
        if target is None:
            continue
        cells = []
        for onset in PHASES:
            dl = np.array([float(r["delay_s"]) for r in faulty if _kind(r["fault_class"]) == prefix
                           and float(r["onset_s"]) == onset and r["detected"] == "true"])
            cells.append(f"{_s(dl.max())} ({_s(float(np.percentile(dl, 90)))}) s" if dl.size else "–")
        lines.append(f"| {label} | ≤ {target:g} s | {' | '.join(cells)} |")
    lines.append("")
    lines.append(f"Healthy field drives: {healthy}, false alarms: **{false}** (also none before any onset "
                 f"of the {len(faulty)} faulty cases)." if false == 0 else
                 f"Healthy field drives: {healthy}, false alarms: **{false}** (healthy drives and before the onsets).")
    # two faults at once
    ok = [all(r["right_wheel"] == "true" and r["isolated"] == "true" for r in rows) and len(rows) == 2
          for rows in two]
    first2 = [all(r["rank"] == "1" for r in rows) for rows in two]
    faults = " and ".join(sorted({f"`{r['fault']}`" for rows in two for r in rows}))
    lines.append(f"Two faults at once ({faults}, configs/scenarios/two-faults-field.toml): both detected on "
                 f"their own wheel and named in {sum(ok)}/{len(two)} vehicles, both named first in "
                 f"{sum(first2)}/{len(two)}.")
    lines.append("")
    lines.append(f"The same rear-left faults of the first {min(n, PLANT_VEHICLES)} vehicles, injected "
                 "(co-simulation, the table above) and simulated in the plant itself:")
    lines.append("")
    lines.append(plant_table(out, n))
    return "\n".join(lines)


def plant_table(out: Path, n: int) -> str:
    """The same faults injected (co-simulation) and simulated in the plant, side by side."""
    lines = ["| rear-left fault, onset | injected: ranked 1st | \\|error\\| max | in the plant: ranked 1st | \\|error\\| max |",
             "|---|---|---|---|---|"]
    for name, _ in PLANT:
        fault = "rho_rl" if name.startswith("puncture") else "R_rl"
        for onset, phase in PHASES.items():
            cells = []
            for sub in ("campaign", "plant"):
                rs = [r for k in range(min(n, PLANT_VEHICLES)) for r in _rows(out / f"vehicle-{k:02d}" / sub / "cases.csv")
                      if r["fault"] == fault and r["onset_s"] and float(r["onset_s"]) == onset]
                det = [r for r in rs if r["detected"] == "true"]
                errs = [abs(float(r["estimate_error"])) for r in det if r["rank"] == "1" and r["estimate_error"]]
                cells += [f"{sum(r['rank'] == '1' for r in det)}/{len(rs)}", f"{100 * max(errs):.1f} %" if errs else "–"]
            label = dict((p, lab) for p, lab, _ in KINDS)[_kind(name)]
            lines.append(f"| {label}, {onset:g} s ({phase}) | {' | '.join(cells)} |")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# the dry/snow sweeps


def run_sweeps(out: Path) -> dict[str, float]:
    t0 = time.monotonic()
    out.mkdir(parents=True, exist_ok=True)
    samples = ROOT / "sample_logs"
    params = out / "params.toml"
    if not params.exists():
        bgfdi("identify", samples / "lift_calibration.csv.gz", "--road", samples / "road_calibration.csv.gz",
              "-o", params)
    for road in ("dry", "snow"):
        drive = out / f"{road}.csv.gz"
        if not drive.exists():
            sc = out / f"{road}.toml"
            sc.write_text(f'name = "cruise-{road}"\ndescription = "The 78 s cruise on {road}."\n\n'
                          f'[[road]]\nfrom_s = 0.0\nsurface = "{road}"\n', encoding="utf-8")
            bgfdi("simulate", "--profile", "cruise", "--duration", "78", "--rate", RATE, "--seed", "7", "-s", sc,
                  "-o", drive)
        if not (out / road / "metrics.json").exists():
            bgfdi("evaluate", drive, "-p", params, "-o", out / road, "--sweep", "-j", "2", "--no-report")
    # the cost and benefit of declaring the road dry: the punctures swept on the dry drive, and the
    # snow drive's false alarms, with [uncertainty] road = ["dry"]
    dry_only = out / "dry-only.toml"
    dry_only.write_text('extend = "builtin:robucar"\nname = "robucar-dry-only"\n\n[uncertainty]\nroad = ["dry"]\n',
                        encoding="utf-8")
    punctures = out / "punctures.toml"
    punctures.write_text('name = "punctures"\n' + "".join(
        f'\n[[fault]]\ntarget = "rho"\nwheel = "{w}"\nvalue = -0.02\n' for w in ("fl", "fr", "rl", "rr")),
        encoding="utf-8")
    for road, sweep in (("dry", True), ("snow", False)):
        dest = out / f"{road}-declared-dry"
        if not (dest / "metrics.json").exists():
            bgfdi("evaluate", out / f"{road}.csv.gz", "--config", dry_only, "-p", params, "--catalogue", punctures,
                  "-o", dest, "-j", "2", "--no-report", *(["--sweep"] if sweep else []))
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return {"wall_s": round(time.monotonic() - t0, 1), "cpu_s": round(ru.ru_utime + ru.ru_stime, 1),
            "load_average": [round(x, 2) for x in os.getloadavg()]}


def _range(values: list[float], unit: str) -> str:
    lo, hi = min(values, key=abs), max(values, key=abs)
    g = (lambda v: f"×{v:.6g}") if unit == "×" else (lambda v: f"{v:+.2g}".replace("-", "−"))
    txt = g(lo) if g(lo) == g(hi) else f"{g(lo)} … {g(hi)}"
    return txt + ("" if unit == "×" else f" {unit}")


def sweep_table(out: Path) -> str:
    """Per FSM target and fault kind, the smallest magnitude detected in every case, over the four
    wheels, dry and snow."""
    docs = {road: json.loads((out / road / "metrics.json").read_text(encoding="utf-8")) for road in ("dry", "snow")}
    units = {"R": "Ω", "L": "H", "ke": "V·s/rad", "Je": "kg·m²", "fe": "N·m·s/rad", "K": "N·m/rad", "Js": "kg·m²",
             "fs": "N·m·s/rad", "rho": "m", "Fx": "N", "voltage": "V", "current": "A", "motor_angle": "rad",
             "wheel_angle": "rad", "speed": "m/s", "yaw_rate": "rad/s"}
    groups: dict[str, dict[str, list]] = {}
    for road, doc in docs.items():
        for cls, sw in doc["sweep"].items():
            fault, _, kind = cls.partition(":")
            target = fault if fault in ("speed", "yaw_rate") else fault.rpartition("_")[0]
            key = f"{target} {kind}".strip()
            groups.setdefault(key, {"dry": [], "snow": []})[road].append(sw["minimal_magnitude"])
            groups[key][road + "-limited"] = groups[key].get(road + "-limited", []) + [bool(sw["resolution_limited"])]
    lines = ["| fault | dry | snow |", "|---|---|---|"]
    declared = {road: json.loads((out / f"{road}-declared-dry" / "metrics.json").read_text(encoding="utf-8"))
                for road in ("dry", "snow")}
    order = ("R", "L", "ke", "Je", "fe", "K", "Js", "fs", "rho", "Fx", "voltage", "current", "motor_angle",
             "wheel_angle", "speed", "yaw_rate")
    kinds = ("", "bias", "gain", "drift")
    for key, by in sorted(groups.items(), key=lambda kv: (order.index(kv[0].partition(" ")[0]),
                                                         kinds.index(kv[0].partition(" ")[2]))):
        target, _, kind = key.partition(" ")
        unit = "×" if kind == "gain" else (units[target] + ("/s" if kind == "drift" else "")).replace("/s/s", "/s²")
        cells = []
        for road in ("dry", "snow"):
            v = by[road]
            if any(x is None for x in v) or not v:
                cells.append("missed somewhere")
            else:  # every probe detected: the minimum is at most the smallest probe
                cells.append(("≤ " if any(by[road + "-limited"]) else "") + _range([float(x) for x in v], unit))
        lines.append(f"| `{key}` | {cells[0]} | {cells[1]} |")
    rho = [float(sw["minimal_magnitude"]) for sw in declared["dry"]["sweep"].values() if sw["minimal_magnitude"]]
    snow = declared["snow"]["metrics"]["overall"]
    snow_false = snow.get("false_alarms_healthy", snow["false_alarms"])
    lines.append("")
    lines.append(f"Declaring the road dry (`[uncertainty] road = [\"dry\"]`) instead of the default dry to snow: "
                 f"the smallest puncture detected on the dry drive is {_range(rho, 'm')} "
                 f"({100 * max(rho, key=abs) / 0.28:.2f} % of ρ = 0.28 m; default range: the `rho` row); "
                 f"the healthy snow drive (the same cruise) then raises {snow_false} false alarm(s).")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", type=Path, default=None)
    ap.add_argument("--vehicles", type=int, default=20)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--sweeps", action="store_true", help="the dry/snow minimal-detectable sweeps instead")
    ap.add_argument("--tables-only", action="store_true", help="rebuild the tables from OUTPUT, run nothing")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--readme", action="store_true", help="rewrite the README block")
    g.add_argument("--check", action="store_true", help="exit 1 when the README block differs")
    a = ap.parse_args(argv)
    which = "sweeps" if a.sweeps else "campaign"
    out = (a.output or ROOT / "out" / ("sweep-road" if a.sweeps else "field")).resolve()
    if not a.tables_only:
        timing = run_sweeps(out) if a.sweeps else run_campaign(out, a.vehicles, a.seed)
        (out / "timing.json").write_text(json.dumps(timing, indent=2) + "\n", encoding="utf-8")
        print(f"field_campaign: {json.dumps(timing)}", file=sys.stderr)
    block = sweep_table(out) if a.sweeps else campaign_tables(out, a.vehicles)
    (out / f"{which}.md").write_text(block + "\n", encoding="utf-8")
    print(block)
    begin, end = BLOCKS[which]
    return update(README, begin, end, block, check=a.check, what=f"the {which} block", write=a.readme)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))

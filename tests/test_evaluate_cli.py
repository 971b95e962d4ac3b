"""``bgfdi evaluate``: the campaign files, JUnit XML against cases.csv, gates, progress, bad input,
determinism; the catalogue, metrics and gate language as library calls."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from _support.fuzz import examples
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from bgfdi_cli.cli import main
from bgfdi_cli.config import load_config
from bgfdi_cli.evaluation import (
    HEALTHY,
    CaseResult,
    GateError,
    campaign_metrics,
    default_catalogue,
    parse_catalogue,
    parse_gate,
)
from bgfdi_cli.isolation import build_fsm
from bgfdi_cli.params import ParameterSet

ROOT = Path(__file__).resolve().parent.parent
NORMAL = ROOT / "sample_logs" / "normal.csv.gz"
OTHER = Path(__file__).resolve().parent / "data" / "vehicles" / "other.toml"

# three faults the reference parameters detect on the shipped drive, and one they cannot (a stuck
# speed sensor at cruise holds the value it reads anyway)
CATALOGUE = """name = "small"
onsets = [50.0]

[[fault]]
target = "rho"
wheel = "rl"
value = -0.02

[[fault]]
target = "current"
wheel = "fr"
kind = "bias"
magnitudes = [3.0, 5.0]

[[fault]]
target = "speed"
kind = "stuck"
"""


def _run(args: list[str]) -> object:
    return CliRunner().invoke(main, args, catch_exceptions=False)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    d = tmp_path_factory.mktemp("campaign")
    (d / "cat.toml").write_text(CATALOGUE, encoding="utf-8")
    r = _run(["evaluate", str(NORMAL), "-o", str(d / "out"), "--catalogue", str(d / "cat.toml"),
              "--require", "rho_rl.tdr>=1", "--require", "false_alarms==0", "--sweep", "--sweep-steps", "3"])
    return d, r


def _cases(out: Path) -> list[dict[str, str]]:
    with (out / "cases.csv").open(encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_campaign_files_and_outcomes(campaign: tuple[Path, object]) -> None:
    d, r = campaign
    out = d / "out"
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in out.iterdir()) == ["cases.csv", "cases.parquet", "junit.xml", "metrics.json",
                                                     "report.pdf"]
    rows = _cases(out)
    assert [(x["fault_class"], x["magnitude"], x["onset_s"]) for x in rows] == [
        ("healthy", "", ""), ("rho_rl", "-0.02", "50.0"), ("current_fr:bias", "3.0", "50.0"),
        ("current_fr:bias", "5.0", "50.0"), ("speed:stuck", "", "50.0")]
    by = {(x["fault_class"], x["magnitude"]): x for x in rows}
    puncture = by[("rho_rl", "-0.02")]
    assert puncture["detected"] == "true" and puncture["first_residual"] == "r3_rl"
    assert puncture["right_wheel"] == "true" and "rho_rl" in puncture["candidates"].split(";")
    assert 0 < float(puncture["delay_s"]) <= 3.0
    assert by[("current_fr:bias", "5.0")]["first_residual"] in ("r1_fr", "r2_fr")
    assert by[("speed:stuck", "")]["outcome"] == "missed"
    assert by[("healthy", "")]["false_alarms"] == "0"
    table = pq.read_table(out / "cases.parquet").to_pylist()
    assert [t["fault_class"] for t in table] == [x["fault_class"] for x in rows]
    assert [t["detected"] for t in table] == [None, True, *[x["detected"] == "true" for x in rows[2:]]]
    m = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    assert m["metrics"]["overall"]["cases"] == 4
    assert m["metrics"]["overall"]["detected"] == sum(x["detected"] == "true" for x in rows)
    assert m["metrics"]["classes"]["speed:stuck"]["tdr"] == 0.0
    assert m["metrics"]["confusion"]["speed"] == {"missed": 1}
    assert [g["passed"] for g in m["gates"]] == [True, True]
    assert m["catalogue"]["name"] == "small" and m["provenance"]["logs"][0]["sha256"]
    assert "gate held: rho_rl.tdr>=1" in r.output


def test_sweep_bisects_to_the_smallest_magnitude_detected_everywhere(campaign: tuple[Path, object]) -> None:
    d, _ = campaign
    sw = json.loads((d / "out" / "metrics.json").read_text(encoding="utf-8"))["sweep"]
    assert sorted(sw) == ["current_fr:bias", "rho_rl"]  # stuck has no magnitude to sweep
    for name, s in sw.items():
        probes = s["probes"]
        largest = max(abs(p["magnitude"]) for p in probes)
        assert largest == {"rho_rl": 0.02, "current_fr:bias": 5.0}[name]
        assert len(probes) == 4  # the largest, then 3 halvings
        m = s["minimal_magnitude"]
        assert m is not None and any(p["magnitude"] == m for p in probes)
        for p in probes:  # detected in every case at and above the minimum, missed somewhere below it
            assert (p["tdr"] == 1.0) == (abs(p["magnitude"]) >= abs(m)), (name, p, m)
        assert s["resolution_limited"] == all(p["tdr"] == 1.0 for p in probes)


#: the JUnit structure Jenkins and GitLab read (the junit-4 schema of Jenkins' dtkit, restated):
#: element → (required attributes, allowed attributes, allowed children in order)
_JUNIT = {
    "testsuites": ((), {"name", "time", "tests", "failures", "disabled", "errors"}, ("testsuite",)),
    "testsuite": (("name", "tests"), {"name", "tests", "failures", "errors", "time", "disabled", "skipped",
                                      "timestamp", "hostname", "id", "package"},
                  ("properties", "testcase", "system-out", "system-err")),
    "testcase": (("name",), {"name", "assertions", "time", "classname", "status"},
                 ("skipped", "error", "failure", "system-out", "system-err")),
    "failure": ((), {"type", "message"}, ()),
}


def _check_junit(el: ET.Element) -> None:
    required, allowed, children = _JUNIT[el.tag]
    assert set(required) <= set(el.attrib) and set(el.attrib) <= allowed, (el.tag, el.attrib)
    order = [children.index(c.tag) for c in el]  # ValueError: a child the schema does not allow
    assert order == sorted(order), el.tag
    for name in ("tests", "failures", "errors", "skipped"):
        if name in el.attrib:
            assert el.attrib[name].isdigit()
    for c in el:
        _check_junit(c)


def test_junit_counts_match_cases_csv(campaign: tuple[Path, object]) -> None:
    d, _ = campaign
    rows = _cases(d / "out")
    root = ET.parse(d / "out" / "junit.xml").getroot()
    _check_junit(root)
    assert root.tag == "testsuites"
    suites = root.findall("testsuite")
    assert [s.get("name") for s in suites] == ["healthy", "rho_rl", "current_fr:bias", "speed:stuck"]
    assert int(root.get("tests")) == len(rows) == sum(len(s.findall("testcase")) for s in suites)
    assert int(root.get("failures")) == sum(x["outcome"] != "pass" for x in rows)
    for s in suites:
        mine = [x for x in rows if x["fault_class"] == s.get("name")]
        cases = s.findall("testcase")
        assert int(s.get("tests")) == len(cases) == len(mine)
        assert int(s.get("failures")) == sum(c.find("failure") is not None for c in cases) == \
            sum(x["outcome"] != "pass" for x in mine)
        for c, x in zip(cases, mine, strict=True):
            f = c.find("failure")
            assert (f is None) == (x["outcome"] == "pass")
            if f is not None:
                assert f.get("type") == x["outcome"] and "\n" not in f.get("message")
                assert f.get("message")


def test_a_gate_that_cannot_hold_exits_1_naming_it(tmp_path: Path) -> None:
    shutil.copy(ROOT / "sample_logs" / "puncture_rl.csv.gz", tmp_path / "p.csv.gz")
    shutil.copy(ROOT / "sample_logs" / "puncture_rl.truth.json", tmp_path / "p.truth.json")
    r = CliRunner().invoke(main, ["evaluate", "--truth", str(tmp_path / "p.csv.gz"), "-o", str(tmp_path / "o"),
                                  "--no-report", "--require", "tdr>=0.5", "--require", "rho_rl.delay_max_s<0.01"])
    assert r.exit_code == 1
    assert "bgfdi: gate failed: rho_rl.delay_max_s<0.01: delay_max_s = " in r.stderr
    assert "tdr>=0.5" not in r.stderr
    rows = _cases(tmp_path / "o")
    assert [(x["fault_class"], x["detected"], x["first_residual"]) for x in rows] == [("rho_rl", "true", "r3_rl")]
    assert not (tmp_path / "o" / "report.pdf").exists()


def test_outputs_are_deterministic_and_quiet_means_quiet(tmp_path: Path) -> None:
    args = ["evaluate", "--truth", str(ROOT / "sample_logs" / "normal.csv.gz"),
            str(ROOT / "sample_logs" / "current_bias_rl.csv.gz")]
    r1 = CliRunner().invoke(main, [*args, "-o", str(tmp_path / "a")])
    r2 = CliRunner().invoke(main, ["-q", *args, "-o", str(tmp_path / "b")])
    assert r1.exit_code == r2.exit_code == 0, r1.output
    assert "bgfdi: evaluate: 2/2 cases (100 %)" in r1.stderr  # plain lines: stderr is no terminal
    # -q quiets stderr only: the result line stays on stdout
    assert r2.stderr == "" and r2.stdout == r1.stdout.replace(str(tmp_path / "a"), str(tmp_path / "b"))
    for name in ("cases.csv", "cases.parquet", "metrics.json", "junit.xml", "report.pdf"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    rows = _cases(tmp_path / "a")
    assert [x["fault_class"] for x in rows] == [HEALTHY, "current_rl:bias"]


@pytest.mark.parametrize(("args", "needle"), [
    (["--require", "tdr>>1"], "expected [SCOPE.]METRIC OP NUMBER"),
    (["--require", "tdrr>=1"], "unknown metric 'tdrr'"),
    (["--truth", "--sweep"], "--catalogue and --sweep do not apply"),
])
def test_bad_gates_and_options_exit_2(tmp_path: Path, args: list[str], needle: str) -> None:
    r = CliRunner().invoke(main, ["evaluate", str(NORMAL), "-o", str(tmp_path / "o"), *args])
    assert r.exit_code == 2 and needle in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_bad_catalogue_and_missing_truth_exit_2(tmp_path: Path) -> None:
    (tmp_path / "c.toml").write_text('[[fault]]\ntarget = "R"\nwheel = "rl"\nvalue = 0.1\nstart = 3.0\n')
    r = CliRunner().invoke(main, ["evaluate", str(NORMAL), "-o", str(tmp_path / "o"), "--catalogue",
                                  str(tmp_path / "c.toml")])
    assert r.exit_code == 2 and "c.toml" in r.stderr and "fault[1].start" in r.stderr
    (tmp_path / "neg.toml").write_text('onsets = [30.0]\n[[fault]]\ntarget = "R"\nwheel = "rl"\nvalue = -0.5\n')
    r = CliRunner().invoke(main, ["evaluate", str(NORMAL), "-o", str(tmp_path / "o"), "--catalogue",
                                  str(tmp_path / "neg.toml")])
    assert r.exit_code == 2 and "neg.toml: R_rl at magnitude -0.5 from 30 s on normal.csv.gz:" in r.stderr
    assert not (tmp_path / "o").exists()
    shutil.copy(NORMAL, tmp_path / "n.csv.gz")
    r = CliRunner().invoke(main, ["evaluate", "--truth", str(tmp_path / "n.csv.gz"), "-o", str(tmp_path / "o")])
    assert r.exit_code == 2 and "n.truth.json" in r.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_subprocess_truth_campaign(tmp_path: Path) -> None:
    cp = subprocess.run([sys.executable, "-m", "bgfdi_cli", "evaluate", "--truth",
                         str(ROOT / "sample_logs" / "puncture_rl.mcap"), "-o", str(tmp_path / "o"), "--no-report",
                         "--require", "correct_wheel_rate>=1"], capture_output=True, text=True, check=False)
    assert cp.returncode == 0, cp.stderr
    rows = _cases(tmp_path / "o")
    assert (rows[0]["fault"], rows[0]["detected"], rows[0]["first_residual"]) == ("rho_rl", "true", "r3_rl")


# ------------------------------------------------------------------------------------------------
# library: catalogue, metrics, gates


def test_default_catalogue_covers_every_fsm_column_at_documented_magnitudes() -> None:
    cfg = load_config()
    cat = default_catalogue(ParameterSet.from_config(cfg))
    assert {c.fault for c in cat.classes} == set(build_fsm().faults)
    by = {c.name: c for c in cat.classes}
    assert by["R_rl"].magnitudes == (0.1,) and by["rho_fl"].magnitudes == (-0.02,)
    sensors = [f for f in build_fsm().faults if f.split("_")[0] in ("voltage", "current", "motor", "wheel")
               or f in ("speed", "yaw_rate")]
    for f in sensors:
        assert {by[f"{f}:{k}"].kind for k in ("bias", "gain", "stuck", "drift")} == {"bias", "gain", "stuck", "drift"}
    assert by["current_rr:drift"].template.max == 5.0 and by["current_rr:drift"].magnitudes == (0.5,)
    assert cat.onsets_for(by["R_rl"], (0.0, 100.0)) == (40.0, 65.0)


def test_default_catalogue_scales_to_another_vehicle() -> None:
    ref, other = load_config(), load_config(OTHER)
    cat = default_catalogue(ParameterSet.from_config(other), ref)
    by = {c.name: c for c in cat.classes}
    assert by["R_rl"].magnitudes[0] == pytest.approx(0.1 * other.chain.R / ref.chain.R, rel=1e-3)
    assert by["rho_rl"].magnitudes[0] == pytest.approx(-0.02 * other.vehicle.rho / ref.vehicle.rho, rel=1e-3)
    rated = (other.vehicle.motor_power / other.vehicle.supply_voltage) / (ref.vehicle.motor_power / ref.vehicle.supply_voltage)
    assert by["current_fl:bias"].magnitudes[0] == pytest.approx(5.0 * rated, rel=1e-3)
    assert by["speed:bias"].magnitudes[0] == 0.05 and by["voltage_fl:gain"].magnitudes[0] == 1.1


def test_catalogue_errors_name_the_field() -> None:
    with pytest.raises(Exception, match=r"fault\[1\]\.magnitudes: a stuck fault has no magnitude"):
        parse_catalogue({"fault": [{"target": "speed", "kind": "stuck", "magnitudes": [1.0]}]}, "c.toml")
    with pytest.raises(Exception, match=r"fault\[2\]\.name: 'R_rl' is given twice"):
        parse_catalogue({"fault": [{"target": "R", "wheel": "rl", "value": 0.1},
                                   {"target": "R", "wheel": "rl", "value": 0.2}]}, "c.toml")
    with pytest.raises(Exception, match="dropout is not evaluated"):
        parse_catalogue({"fault": [{"target": "speed", "kind": "dropout"}]}, "c.toml")


def _row(cls: str, **kw: object) -> CaseResult:
    base = dict(log="a.csv", fault_class=cls, fault=cls.split(":")[0], target="R", kind=None, wheel="rl",
                magnitude=0.1, onset_s=10.0, detected=True, delay_s=1.0, first_residual="r1_rl", right_wheel=True,
                candidates=("L_rl", "R_rl"), isolated=True, rank=2, n_candidates=2, false_alarms=0, duration_s=72.0)
    base.update(kw)
    return CaseResult(**base)  # type: ignore[arg-type]


def test_metrics_exact_counts() -> None:
    rows = [
        _row(HEALTHY, fault="", detected=None, delay_s=None, onset_s=None, candidates=(), false_alarms=2),
        _row("R_rl", delay_s=1.0),
        _row("R_rl", delay_s=3.0, rank=1, candidates=("R_rl",), n_candidates=1),
        _row("R_rl", detected=False, delay_s=None, candidates=(), isolated=False, rank=None, n_candidates=None,
             first_residual=None, right_wheel=None),
        _row("R_rl", delay_s=2.0, right_wheel=False, isolated=False, rank=None, candidates=("ke_fl",), false_alarms=1),
    ]
    m = campaign_metrics(rows, ["R_rl"])
    c = m["classes"]["R_rl"]
    assert (c["cases"], c["detected"], c["tdr"], c["missed_rate"]) == (4, 3, 0.75, 0.25)
    assert (c["delay_median_s"], c["delay_max_s"]) == (2.0, 3.0)
    assert c["delay_p90_s"] == pytest.approx(2.8)
    assert c["correct_wheel_rate"] == pytest.approx(2 / 3, abs=1e-6) and c["fia"] == pytest.approx(2 / 3, abs=1e-6)
    assert c["ranked_first_rate"] == pytest.approx(1 / 3, abs=1e-6)
    assert c["mean_candidates"] == pytest.approx(5 / 3, abs=1e-6)
    assert m["overall"]["false_alarms"] == 3 and m["overall"]["false_alarms_healthy"] == 2
    assert m["overall"]["false_alarms_per_hour"] == pytest.approx(2 / 0.02)
    assert m["confusion"] == {"R_rl": {"L_rl": 1, "R_rl": 1, "ke_fl": 1, "missed": 1}}
    assert [r.outcome for r in rows] == ["false_alarm", "pass", "pass", "missed", "false_alarm"]
    assert parse_gate("R_rl.tdr>=0.75").check(m).passed
    assert not parse_gate("tdr>0.75").check(m).passed
    assert parse_gate("a.hours < 1").check(m).passed is True
    assert not parse_gate("nosuch.tdr>=0").check(m).passed


def test_gate_language_is_parsed_not_evaluated() -> None:
    g = parse_gate(" current_fr:bias.delay_p90_s <= 5 ")
    assert (g.scope, g.metric, g.op, g.threshold) == ("current_fr:bias", "delay_p90_s", "<=", 5.0)
    for bad in ("__import__('os').system('true')", "tdr >= 0.9 or 1", "tdr", "tdr => 1", "tdr>=1e"):
        with pytest.raises(GateError):
            parse_gate(bad)


@pytest.mark.fuzz
@settings(max_examples=examples(), deadline=None)
@given(scope=st.one_of(st.none(), st.from_regex(r"[A-Za-z_][\w:-]{0,12}", fullmatch=True)),
       metric=st.sampled_from(["tdr", "delay_p90_s", "false_alarms", "fia"]),
       op=st.sampled_from(["<=", ">=", "==", "!=", "<", ">"]),
       value=st.floats(min_value=-1e6, max_value=1e6, allow_nan=False), junk=st.text(max_size=20))
def test_gate_parser_properties(scope: str | None, metric: str, op: str, value: float, junk: str) -> None:
    text = f"{'' if scope is None else scope + '.'}{metric} {op} {value!r}"
    g = parse_gate(text)
    assert (g.scope, g.metric, g.op, g.threshold) == (scope, metric, op, value)
    try:  # anything else parses to a gate or is refused with GateError, never another error
        parse_gate(junk)
    except GateError:
        pass


@pytest.mark.slow
def test_jobs_give_the_same_bytes(campaign: tuple[Path, object]) -> None:
    d, _ = campaign
    r = _run(["evaluate", str(NORMAL), "-o", str(d / "j2"), "--catalogue", str(d / "cat.toml"), "-j", "2",
              "--require", "rho_rl.tdr>=1", "--require", "false_alarms==0", "--sweep", "--sweep-steps", "3"])
    assert r.exit_code == 0, r.output
    for name in ("cases.csv", "cases.parquet", "metrics.json", "junit.xml", "report.pdf"):
        assert (d / "j2" / name).read_bytes() == (d / "out" / name).read_bytes(), name

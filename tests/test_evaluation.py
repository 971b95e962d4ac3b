"""The detection claims of the README as a small campaign: ``bgfdi evaluate`` on the shipped healthy
drive with the parameters identified from the shipped calibration logs and the faults of
``configs/catalogues/scenarios.toml`` (the paper's scenarios and two sensor biases, rear-left
wheel, two onsets), checked by its CI gates and against an independent oracle: the fault signature
of docs/design.md §4 typed by hand below, not the tool's FSM. ``make evaluate`` runs the larger
campaigns (the default catalogue, an unseen vehicle)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from bgfdi_cli.cli import main

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "sample_logs"
CATALOGUE = ROOT / "configs" / "catalogues" / "scenarios.toml"

#: the residuals each fault class may raise first (its signature, typed from docs/design.md §4),
#: and the longest admissible detection delay [s] (None: no claim)
ORACLE: dict[str, tuple[frozenset[str], float | None]] = {
    "resistance-ramp-rl": (frozenset({"r1_rl"}), 20.0),
    "friction-ramp-rl": (frozenset({"r2_rl"}), None),
    "puncture-rl": (frozenset({"r3_rl"}), 3.0),
    "current-bias-rl": (frozenset({"r1_rl", "r2_rl"}), None),
    "speed-bias": (frozenset({"r3_fl", "r3_fr", "r3_rl", "r3_rr"}), None),
}
#: the FSM column each class is a fault of
COLUMN = {"resistance-ramp-rl": "R_rl", "friction-ramp-rl": "fe_rl", "puncture-rl": "rho_rl",
          "current-bias-rl": "current_rl", "speed-bias": "speed"}
GATES = ["resistance-ramp-rl.delay_max_s<=20", "puncture-rl.delay_max_s<=3", "tdr>=1", "false_alarms==0",
         "correct_wheel_rate>=1", "fia>=1"]


@pytest.fixture(scope="module")
def campaign(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    d = tmp_path_factory.mktemp("claims")
    r = CliRunner().invoke(main, ["identify", str(SAMPLES / "lift_calibration.csv.gz"), "--road",
                                  str(SAMPLES / "road_calibration.csv.gz"), "-o", str(d / "params.toml")],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    args = ["evaluate", str(SAMPLES / "normal.csv.gz"), "-p", str(d / "params.toml"), "--catalogue", str(CATALOGUE),
            "-o", str(d / "out"), "--no-report"]
    for g in GATES:
        args += ["--require", g]
    return d, CliRunner().invoke(main, args, catch_exceptions=False)


def test_every_gate_of_the_claims_holds(campaign: tuple[Path, object]) -> None:
    d, r = campaign
    assert r.exit_code == 0, r.output
    doc = json.loads((d / "out" / "metrics.json").read_text(encoding="utf-8"))
    assert [(g["gate"], g["passed"]) for g in doc["gates"]] == [(g, True) for g in GATES]


def test_cases_against_the_hand_typed_signatures(campaign: tuple[Path, object]) -> None:
    d, _ = campaign
    with (d / "out" / "cases.csv").open(encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert rows[0]["fault_class"] == "healthy" and rows[0]["false_alarms"] == "0"
    faulty = rows[1:]
    assert sorted({x["fault_class"] for x in faulty}) == sorted(ORACLE)
    assert sorted(float(x["onset_s"]) for x in faulty) == [30.0] * 5 + [50.0] * 5
    for x in faulty:
        first, within = ORACLE[x["fault_class"]]
        assert x["fault"] == COLUMN[x["fault_class"]]
        assert x["detected"] == "true" and x["first_residual"] in first, x
        assert float(x["delay_s"]) > 0 and (within is None or float(x["delay_s"]) <= within), x
        assert COLUMN[x["fault_class"]] in x["candidates"].split(";"), x
        assert x["false_alarms"] == "0" and x["outcome"] == "pass"

"""The field campaign's pieces: two faults on two wheels through the command line (inject, then
evaluate --truth), the field catalogue's onsets against the field profile's own breakpoints, and
the campaign script's vehicles (chain parameters within ±10 %, read back by bgfdi)."""

from __future__ import annotations

import csv
import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from bgfdi_cli.cli import main
from bgfdi_cli.config import load_config

ROOT = Path(__file__).resolve().parents[1]
TWO = ROOT / "configs" / "scenarios" / "two-faults-field.toml"


def _cases(folder: Path) -> list[dict[str, str]]:
    with (folder / "cases.csv").open(encoding="utf-8") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def field_drive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """10 s of the field drive (the wet left bend from 4 s), reference vehicle, 200 Hz."""
    d = tmp_path_factory.mktemp("field")
    r = CliRunner().invoke(main, ["simulate", "--profile", "field", "-s", str(ROOT / "configs" / "drives" / "field.toml"),
                                  "--duration", "10", "--rate", "200", "--seed", "5", "-o", str(d / "field.csv.gz"), "-q"])
    assert r.exit_code == 0, r.output
    return d


def test_two_faults_on_two_wheels_each_named_on_its_own_wheel_through_the_cli(field_drive: Path) -> None:
    d = field_drive
    r = CliRunner().invoke(main, ["inject", str(d / "field.csv.gz"), "-s", str(TWO), "-o", str(d / "two.csv.gz"), "-q"])
    assert r.exit_code == 0, r.output
    cp = subprocess.run([sys.executable, "-m", "bgfdi_cli", "evaluate", "--truth", str(d / "two.csv.gz"),
                         "-o", str(d / "scored"), "--no-report", "-q"], capture_output=True, text=True, check=False)
    assert cp.returncode == 0, cp.stderr
    rows = {r["fault"]: r for r in _cases(d / "scored")}
    assert set(rows) == {"rho_rl", "current_fr"}
    cur, rho = rows["current_fr"], rows["rho_rl"]
    assert cur["right_wheel"] == "true" and cur["first_residual"] in ("r1_fr", "r2_fr") and cur["rank"] == "1", cur
    assert abs(float(cur["estimate_error"])) < 0.2  # its size too
    assert (rho["right_wheel"], rho["first_residual"], rho["isolated"]) == ("true", "r3_rl", "true"), rho
    # the puncture's own wheel only, never a merged list; in a bend on the wet stretch a radius and
    # an external force on that tire are the leading pair (the tie of docs/design.md §4.1)
    cands = rho["candidates"].split(";")
    assert all(c.endswith("_rl") or c in ("speed", "yaw_rate") for c in cands)
    assert set(cands[:2]) >= {"rho_rl"} and cands[0] in ("rho_rl", "Fx_rl")


def test_field_catalogue_onsets_are_the_profile_s_breakpoints() -> None:
    from bgfdi_cli.evaluation import load_catalogue
    from bgfdi_cli.simulation import PROFILES
    from bgfdi_cli.simulation._drives import YAW_PROFILES

    cat = load_catalogue(ROOT / "configs" / "catalogues" / "field.toml")
    cornering, braking, cruising = cat.onsets_s
    yaw = dict(YAW_PROFILES["field"])
    speed = PROFILES["field"]
    assert yaw[cornering] == max(yaw.values())  # the left bend at its full 0.25 rad/s
    i = [t for t, _ in speed].index(braking)  # regeneration from the drive's top speed begins
    assert speed[i][1] == max(v for _, v in speed) and speed[i + 1][1] == 0.0
    assert cruising == speed[-1][0] == max(yaw) and yaw[cruising] == 0.0  # last bend over, speed held
    targets = {c.template.target for c in cat.classes}
    assert targets == {"R", "fe", "rho", "current", "wheel_angle", "motor_angle", "voltage", "speed"}


def test_campaign_vehicles_within_ten_percent_and_read_back(tmp_path: Path) -> None:
    spec = importlib.util.spec_from_file_location("field_campaign", ROOT / "scripts" / "field_campaign.py")
    assert spec is not None and spec.loader is not None
    fc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fc)
    ref = load_config().chain
    seen = []
    for k in range(3):
        p = tmp_path / f"v{k}.toml"
        p.write_text(fc.vehicle_config(k, 2026), encoding="utf-8")
        chain = load_config(p).chain
        ratios = np.array([getattr(chain, key) / getattr(ref, key) for key in fc.CHAIN])
        assert np.all(np.abs(ratios - 1.0) <= 0.1 + 1e-6) and np.any(np.abs(ratios - 1.0) > 0.01)
        seen.append(tuple(ratios))
    assert len(set(seen)) == 3 and fc.vehicle_config(1, 2026) == fc.vehicle_config(1, 2026)  # seeded

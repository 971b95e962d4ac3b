"""diagnose warns when run with settings the parameter file's w̄ were not identified for."""

from __future__ import annotations

import dataclasses
import logging

from conftest import synthetic_log

from bgfdi_cli.config import load_config
from bgfdi_cli.diagnosis import diagnose
from bgfdi_cli.diagnosis._result import DiagnoseSettings
from bgfdi_cli.params import load_params


def _params():
    ps = load_params(None, load_config())
    return dataclasses.replace(ps, meta={"method": "ls", "persistence_s": 0.2})


def test_shorter_persistence_than_calibrated_warns(caplog):
    log = synthetic_log(n=800)
    with caplog.at_level(logging.WARNING, logger="bgfdi"):
        diagnose(log, _params(), DiagnoseSettings(persistence_s=0.05))
    assert any("persistence 0.05 s is below the 0.2 s" in r.getMessage() for r in caplog.records)


def test_other_differentiator_than_calibrated_warns(caplog):
    log = synthetic_log(n=800)
    with caplog.at_level(logging.WARNING, logger="bgfdi"):
        diagnose(log, _params(), DiagnoseSettings(differentiator="savgol"))
    assert any("identified with the gaussian" in r.getMessage() for r in caplog.records)


def test_matching_settings_do_not_warn(caplog):
    log = synthetic_log(n=800)
    with caplog.at_level(logging.WARNING, logger="bgfdi"):
        diagnose(log, _params(), DiagnoseSettings())
    assert not [r for r in caplog.records if "identified" in r.getMessage()]

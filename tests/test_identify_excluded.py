"""Which window estimates enter δ̄: the decision recorded in the identification result, the
bounds computed from exactly those windows, and the identify report marking the others."""

from __future__ import annotations

import numpy as np
import pytest
from _support.synthetic_lift import lift_run

from bgfdi_cli import WHEELS
from bgfdi_cli.config import load_config
from bgfdi_cli.identification import IdentifySettings, identify
from bgfdi_cli.identification._structured import RESOLVE, windows_in_bounds
from bgfdi_cli.model import CHAIN_KEYS

CFG = load_config()


@pytest.fixture(scope="module")
def result():
    # 1 s windows: some resolve a parameter, some do not
    logs = [lift_run(CFG, duration=20.0, seed=40 + k, path=f"lift{k}.csv") for k in range(2)]
    return identify(logs, CFG, IdentifySettings(method="ls", windows=20))


def test_result_records_the_windows_behind_each_bound(result):
    floor = np.array([CFG.uncertainty.floor[k] for k in CHAIN_KEYS])
    n_used = n_all = 0
    for w in WHEELS:
        r = result.wheels[w]
        used = r.window_in_delta
        assert used.shape == r.window_estimates.shape == (40, 8) and used.dtype == bool
        assert np.allclose(r.window_rel_se_limit.as_array(), RESOLVE * floor)
        for k, key in enumerate(CHAIN_KEYS):
            resolves = r.window_rel_se[:, k] <= RESOLVE * floor[k]
            # a window enters when it resolves the parameter and a second one does too
            assert np.array_equal(used[:, k], resolves & (resolves.sum() >= 2))
            nominal = getattr(r.params, key)
            if used[:, k].any():
                col = r.window_estimates[used[:, k], k]
                spread = np.max(np.abs(col - col.mean())) / abs(nominal)
            else:
                spread = 3 * getattr(r.rel_se, key)
            assert getattr(r.delta, key) == pytest.approx(max(spread, floor[k]), rel=1e-12)
            n_used, n_all = n_used + int(used[:, k].sum()), n_all + used.shape[0]
    assert 0.2 * n_all < n_used < 0.9 * n_all  # the runs exercise both sides of the rule


def test_two_resolving_windows_are_needed():
    rel = np.array([[0.001, 0.001], [0.5, 0.001], [0.5, 0.5]])
    floor = np.array([0.01, 0.01])
    used = windows_in_bounds(rel, floor)
    # parameter 0: one window resolves it, so none enters; parameter 1: two do
    assert used.tolist() == [[False, True], [False, True], [False, False]]


def test_report_marks_the_excluded_windows():
    from matplotlib.figure import Figure

    from bgfdi_cli.report._identify import _windows

    ax = Figure().add_subplot()
    est = 2.0 * np.array([1.0, 1.01, 1.05, 1.5, 0.7, 0.99])
    used = np.array([True, False, True, True, False, True])
    _windows(ax, est, 2.0, 0.02, (2.0 * 0.92, 2.0 * 1.08), used, 0.0025)
    by_label: dict[str, list[int]] = {}
    for ln in ax.get_lines():
        by_label.setdefault(ln.get_label(), []).extend(int(x) for x in ln.get_xdata())
    assert by_label["window LS, inside ±δ̄"] == [0, 5]
    assert by_label["window excluded from δ̄"] == [1]
    assert by_label["window outside ±δ̄"] == [2]
    assert by_label["window outside ±δ̄, beyond the axis"] == [3]
    assert by_label["window excluded from δ̄, beyond the axis"] == [4]
    assert [t.get_text() for t in ax.texts] == ["2 of 6 excluded (SE > 0.25 %)"]
    ax2 = Figure().add_subplot()
    _windows(ax2, est, 2.0, 0.02, (2.0 * 0.92, 2.0 * 1.08), np.zeros(6, bool), 0.0025)
    assert [t.get_text() for t in ax2.texts] == ["no window in δ̄ (two with SE ≤ 0.25 % needed):\nδ̄ from 3 SE or the floor"]

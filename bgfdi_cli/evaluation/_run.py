"""Running a campaign: the cases in this process or on worker processes, and the sweep.

Cases go to the workers grouped by log and fault class (one task = one class's magnitudes and
onsets on one log), so each worker reads a log once and reuses its healthy replay; results come
back in case order whatever the scheduling, so the tables are byte-identical for any ``jobs``.
The worker processes of ``jobs`` > 1 are :func:`bgfdi_cli.fleet.run_local`'s (they follow this
process's cancellation); with a Dask scheduler's address (``dask``) the same tasks run on its
workers through :func:`bgfdi_cli.fleet.run_dask` (``distributed`` imported only then). A task
whose workers all died is :class:`CasesLost`, raised before anything is written.
"""

from __future__ import annotations

import pickle
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from itertools import groupby
from pathlib import Path
from typing import Any

from bgfdi_cli import cancel
from bgfdi_cli.evaluation._cases import (
    HEALTHY,
    CampaignRunner,
    Case,
    CaseResult,
    class_cases,
    generate_cases,
    truth_results,
)
from bgfdi_cli.evaluation._catalogue import Catalogue

#: (cases done, cases in all) after each task
Progress = Callable[[int, int], None]


class CasesLost(Exception):
    """Cases (or a ``--truth`` log) no Dask worker brought a result back for: every worker that
    ran the task died (after the scheduler's retries), or the cluster could not run it. An
    internal error (exit 3); raised before any output is written."""

@dataclass(frozen=True)
class RunSpec:
    """What a worker needs to rebuild the campaign's runner (picklable: file paths, not objects)."""

    paths: tuple[str, ...]
    params_path: str | None
    config_path: str | None
    settings: Any
    catalogue: Catalogue | None


def make_runner(spec: RunSpec) -> CampaignRunner:
    from bgfdi_cli.config import load_config
    from bgfdi_cli.params import load_params

    cfg = load_config(spec.config_path)
    return CampaignRunner(spec.paths, load_params(spec.params_path, cfg), cfg, spec.settings, spec.catalogue)


def _tasks(cases: Sequence[Case]) -> list[list[tuple[int, Case]]]:
    indexed = list(enumerate(cases))
    return [list(g) for _, g in groupby(indexed, key=lambda kc: (kc[1].log, kc[1].fault_class))]

# ----------------------------------------------------------------------------------------------
# on worker processes (fleet.run_local) or a Dask cluster (fleet.run_dask): the same tasks, each
# worker (thread) rebuilding its runner from the spec once

#: per worker thread: (the pickled spec, its runner) of the last task it ran
_dask_local = threading.local()


def _spec_runner(spec: RunSpec) -> CampaignRunner:
    """On a worker: the runner of ``spec``, built on this thread's first task of that spec and
    kept for the next (the logs read once, the healthy replays reused)."""
    key = pickle.dumps(spec)
    held = getattr(_dask_local, "held", None)
    if held is None or held[0] != key:
        held = (key, make_runner(spec))
        _dask_local.held = held
    return held[1]


def dask_cases(spec: RunSpec, cases: list[tuple[int, Case]]) -> list[tuple[int, CaseResult]]:
    """A worker's task: one group of cases (one class on one log), a cancellation checkpoint
    before each."""
    runner = _spec_runner(spec)
    out = []
    for k, c in cases:
        cancel.checkpoint()
        out.append((k, runner.run(c)))
    return out


def dask_truth(spec: RunSpec, path: str) -> tuple[list[CaseResult], str]:
    """A worker's task: one ``--truth`` log diagnosed and scored."""
    cancel.checkpoint()
    r = _spec_runner(spec)
    return _truth_one(path, r.params, r.cfg, r.settings)


def _absolute(spec: RunSpec) -> RunSpec:
    """``spec`` with its paths absolute (a relative one taken from this process's folder, which the
    workers must see at the same path)."""
    def full(p: str | None) -> str | None:
        return p if p is None or Path(p).is_absolute() else str(Path.cwd() / p)

    return replace(spec, paths=tuple(str(full(p)) for p in spec.paths), params_path=full(spec.params_path),
                   config_path=full(spec.config_path))


def _on_workers(job: Callable[..., Any], spec: RunSpec, items: Sequence[Any], sizes: Sequence[int],
                address: str | None, jobs: int, what: Callable[[int], str], progress: Progress | None,
                done: int, total: int) -> list[Any]:
    """``job(spec, item)`` for each item as tasks of the Dask scheduler at ``address`` (the spec's
    paths made absolute), or with ``address`` None on ``jobs`` local worker processes
    (:func:`bgfdi_cli.fleet.run_local`: they follow this process's cancellation), results in item
    order; ``sizes[i]`` cases counted done when item ``i`` comes back. Any item lost (its workers
    died): :class:`CasesLost` naming it (``what(i)``) and why."""
    from bgfdi_cli import fleet

    def track(futures: Sequence[Any], n: int) -> Iterator[Any]:
        count = done
        for i, f in enumerate(futures):
            cancel.checkpoint()
            yield f
            count += sizes[i]
            if progress is not None:
                progress(count, total)

    if address is None:
        out = fleet.run_local(job, [(spec, item) for item in items], jobs, track)
    else:
        full = _absolute(spec)
        out = fleet.run_dask(job, [(full, item) for item in items], address, track)
    lost = [(i, r) for i, r in enumerate(out) if isinstance(r, fleet.Lost)]
    if lost:
        i, r = lost[0]
        more = f" (and {len(lost) - 1} more task(s))" if len(lost) > 1 else ""
        raise CasesLost(f"{what(i)}: {r.reason}{more}")
    return out


def _as_given(r: CaseResult, spec: RunSpec) -> CaseResult:
    """A worker's result naming its log as the command line gave it (in ``spec``)."""
    back = dict(zip(_absolute(spec).paths, spec.paths, strict=True))
    return replace(r, log=back.get(r.log, r.log))


def run_cases(runner: CampaignRunner, spec: RunSpec, cases: Sequence[Case], jobs: int = 1,
              progress: Progress | None = None, _done: int = 0, _total: int | None = None,
              dask: str | None = None) -> list[CaseResult]:
    """Every case's result, in case order: in this process with ``runner`` (``jobs`` 1), else on
    ``jobs`` worker processes each rebuilding its runner from ``spec``, or (``dask``, a scheduler's
    address) as tasks of that Dask cluster, whose workers rebuild it likewise (:class:`CasesLost`
    when a task's workers all died)."""
    total = len(cases) if _total is None else _total
    tasks = _tasks(cases)
    results: list[CaseResult | None] = [None] * len(cases)
    done = _done
    if dask is not None or (jobs > 1 and len(tasks) > 1):
        def what(i: int) -> str:
            _, c = tasks[i][0]
            return f"the cases of {c.fault_class} on {spec.paths[c.log]}"

        parts = _on_workers(dask_cases, spec, tasks, [len(t) for t in tasks], dask, jobs, what, progress, done, total)
        for part in parts:
            for k, r in part:
                results[k] = _as_given(r, spec) if dask is not None else r
    else:
        for task in tasks:
            for k, c in task:
                cancel.checkpoint()
                results[k] = runner.run(c)
            done += len(task)
            if progress is not None:
                progress(done, total)
    assert all(r is not None for r in results)
    return [r for r in results if r is not None]


def campaign_cases(runner: CampaignRunner, catalogue: Catalogue) -> list[Case]:
    """The cases of ``catalogue`` on the runner's logs (each log is read here to learn its span)."""
    n = len(runner.paths)
    return generate_cases(catalogue, [runner.span(i) for i in range(n)], [runner.excited(i) or {} for i in range(n)])


def _truth_one(path: str, params: Any, cfg: Any, settings: Any) -> tuple[list[CaseResult], str]:
    from bgfdi_cli.diagnosis import diagnose
    from bgfdi_cli.logs import read_log
    from bgfdi_cli.truth import read_ground_truth

    truth = read_ground_truth(path)
    assert truth is not None  # checked by run_truth before any work
    log = read_log(path, cfg)
    d = diagnose(log, params, settings, cfg, ground_truth=truth.to_json())
    return truth_results(path, d, log), log.provenance.sha256


def run_truth(paths: Sequence[str], params: Any, cfg: Any, settings: Any, progress: Progress | None = None,
              jobs: int = 1, spec: RunSpec | None = None,
              dask: str | None = None) -> tuple[list[CaseResult], dict[int, str]]:
    """``evaluate --truth``: each log diagnosed as it is and scored against the ground truth beside
    it (``<stem>.truth.json``; a log without one is a LogError, exit 2, before any log is read).
    The rows (one per fault of each truth, a healthy row for a truth without fault) and each log's
    sha256, in log order; on ``jobs`` worker processes (rebuilt from ``spec``) when ``jobs`` > 1, or
    as tasks of the Dask scheduler at ``dask`` (with ``spec``; :class:`CasesLost` as for the cases)."""
    from bgfdi_cli.errors import LogError
    from bgfdi_cli.truth import truth_path

    for p in paths:
        if not truth_path(p).is_file():
            raise LogError(f"--truth: no ground truth {truth_path(p).name} beside the log", p)
    parts: list[tuple[list[CaseResult], str]] = []
    if spec is not None and (dask is not None or (jobs > 1 and len(paths) > 1)):
        items = _absolute(spec).paths if dask is not None else spec.paths
        got = _on_workers(dask_truth, spec, items, [1] * len(items), dask, jobs, lambda i: f"the log {paths[i]}",
                          progress, 0, len(paths))
        parts = [([_as_given(r, spec) for r in rows], sha) for rows, sha in got] if dask is not None else got
    else:
        for p in paths:
            cancel.checkpoint()
            parts.append(_truth_one(p, params, cfg, settings))
            if progress is not None:
                progress(len(parts), len(paths))
    rows = [r for part, _ in parts for r in part]
    return rows, {i: sha for i, (_, sha) in enumerate(parts)}


# ----------------------------------------------------------------------------------------------
# the sweep: the smallest magnitude detected in every case, by bisection


@dataclass(frozen=True)
class SweepResult:
    """The sweep of one class.

    fault_class; key : the magnitude field; neutral : the magnitude of no fault (0, or 1 for a gain)
    minimal : the smallest magnitude found detected in every case (within the bisection's
        resolution), None when even the class's largest magnitude is missed somewhere
    probes : (magnitude, detected cases, cases) for each magnitude tried, by magnitude
    (``resolution_limited``: every probe detected, the minimum is at most ``minimal``)
    """

    fault_class: str
    key: str
    neutral: float
    minimal: float | None
    probes: tuple[tuple[float, int, int], ...]

    @property
    def resolution_limited(self) -> bool:
        """Every probe was detected: the true minimum lies at or below :attr:`minimal` (the
        bisection's resolution), not between two probes."""
        return self.minimal is not None and all(d == n for _, d, n in self.probes)

    def to_json(self) -> dict[str, Any]:
        return {"key": self.key, "neutral": self.neutral, "minimal_magnitude": self.minimal,
                "resolution_limited": self.resolution_limited,
                "probes": [{"magnitude": m, "detected": d, "cases": n, "tdr": round(d / n, 6) if n else None}
                           for m, d, n in self.probes]}


def sweep(runner: CampaignRunner, spec: RunSpec, catalogue: Catalogue, steps: int = 6, jobs: int = 1,
          progress: Progress | None = None, dask: str | None = None) -> list[SweepResult]:
    """Per class with a magnitude: bisection between no fault and the class's largest magnitude
    (furthest from neutral) for the smallest magnitude detected in every case (every log × onset);
    ``steps`` halvings (resolution: largest / 2^steps). Classes run side by side, one bisection
    step at a time, so the workers (``jobs`` processes, or the Dask cluster at ``dask``) stay busy."""
    spans = [runner.span(i) for i in range(len(runner.paths))]
    excited = [runner.excited(i) or {} for i in range(len(runner.paths))]
    state: dict[str, dict[str, Any]] = {}
    for cls in catalogue.classes:
        if cls.key is None:
            continue
        neutral = 1.0 if cls.kind == "gain" else 0.0
        hi = max((m for m in cls.magnitudes if m is not None), key=lambda m: abs(m - neutral))
        state[cls.name] = {"cls": cls, "neutral": neutral, "lo": neutral, "hi": float(hi), "probe": float(hi),
                           "probes": {}, "ok": None}
    total = sum(len(_probe_cases(catalogue, s, spans, excited)) for s in state.values()) * (steps + 1)
    done = 0
    for step in range(steps + 1):
        active = [s for s in state.values() if step == 0 or s["ok"]]
        if not active:
            break
        batch: list[Case] = []
        owners: list[str] = []
        for s in active:
            cs = _probe_cases(catalogue, s, spans, excited)
            batch += cs
            owners += [s["cls"].name] * len(cs)
        res = run_cases(runner, spec, batch, jobs, progress, done, total, dask=dask)
        done += len(batch)
        for s in active:
            mine = [r for r, o in zip(res, owners, strict=True) if o == s["cls"].name]
            det = sum(bool(r.detected) for r in mine)
            s["probes"][s["probe"]] = (det, len(mine))
            hit = det == len(mine) and len(mine) > 0
            if step == 0:
                s["ok"] = hit
            elif hit:
                s["hi"] = s["probe"]
            else:
                s["lo"] = s["probe"]
            s["probe"] = _sig((s["lo"] + s["hi"]) / 2.0)
    out = []
    for name, s in state.items():
        probes = tuple(sorted((m, d, n) for m, (d, n) in s["probes"].items()))
        out.append(SweepResult(name, s["cls"].key, s["neutral"], s["hi"] if s["ok"] else None, probes))
    return out


def _sig(x: float) -> float:
    return float(f"{x:.6g}")


def _probe_cases(catalogue: Catalogue, s: dict[str, Any], spans: Sequence[tuple[float, float]],
                 excited: Sequence[Mapping[str, tuple[float, ...]]]) -> list[Case]:
    return [c for i, span in enumerate(spans)
            for c in class_cases(catalogue, s["cls"], i, span, [s["probe"]], excited[i])]


__all__ = ["HEALTHY", "CasesLost", "RunSpec", "SweepResult", "campaign_cases", "make_runner", "run_cases", "run_truth", "sweep"]

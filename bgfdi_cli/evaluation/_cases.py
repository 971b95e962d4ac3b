"""Cases of a campaign and how one is run: inject in memory, diagnose, score (docs/design.md §9).

A :class:`Case` is one log with one fault of the catalogue at one magnitude and onset, or the log
as it is (a healthy case: its alarms are false alarms). :class:`CampaignRunner` keeps each log it
has loaded, its healthy replay (the half of every parameter fault's co-simulation that does not
depend on the fault) and the warmed residual kernels, so N logs × M faults cost N reads, N healthy
replays, the M faulty replays from each onset and N·(M + 1) diagnoses: no file is written.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bgfdi_cli.errors import ScenarioError
from bgfdi_cli.evaluation._catalogue import Catalogue, FaultClass

#: class name of the healthy cases
HEALTHY = "healthy"


@dataclass(frozen=True)
class Case:
    """One case of a campaign.

    log : index of the log in the campaign's list
    fault_class : the class name (:data:`HEALTHY` for the log as it is)
    magnitude : the value of the class's magnitude field, None (healthy, ``stuck``)
    onset_s : the fault's onset [s], None for a healthy case
    """

    log: int
    fault_class: str
    magnitude: float | None = None
    onset_s: float | None = None


@dataclass(frozen=True)
class CaseResult:
    """A case scored against its ground truth (docs/design.md §9, the columns of ``cases.csv``).

    log : the log's path as given; fault_class, fault (FSM column, "" for healthy), target, kind,
    wheel, magnitude, onset_s : what was injected
    detected : an alarm at or after the onset; delay_s : its raise time − onset [s]
    first_residual : the detecting alarm's residual (``r1_rl``); right_wheel : it is on the
        fault's wheel (any wheel for a vehicle-level fault)
    candidates : the candidates of the detecting alarm, in the diagnosis's order
    isolated : the fault is among the candidates of an alarm at or after the onset (FIA)
    rank : its position among the candidates of the first such alarm (1 = named first)
    n_candidates : the size of that alarm's candidate set (the detecting alarm's when not isolated)
    false_alarms : alarms raised before the onset (every alarm of a healthy case)
    duration_s : the log's span [s]
    estimate, estimate_error : the isolating alarm's estimated magnitude when it names the fault
        first [unit of the fault], and its error relative to the truth over the fit window [1]
    """

    log: str
    fault_class: str
    fault: str
    target: str
    kind: str | None
    wheel: str | None
    magnitude: float | None
    onset_s: float | None
    detected: bool | None
    delay_s: float | None
    first_residual: str | None
    right_wheel: bool | None
    candidates: tuple[str, ...]
    isolated: bool | None
    rank: int | None
    n_candidates: int | None
    false_alarms: int
    duration_s: float
    estimate: float | None = None
    estimate_error: float | None = None

    @property
    def healthy(self) -> bool:
        return self.fault_class == HEALTHY

    @property
    def first_candidate(self) -> str | None:
        return self.candidates[0] if self.candidates else None

    @property
    def outcome(self) -> str:
        """``pass``, ``false_alarm`` (an alarm before the onset, or on a healthy case), ``missed``,
        ``wrong_wheel`` (first alarm on another wheel) or ``misisolated`` (the fault never named)."""
        if self.false_alarms:
            return "false_alarm"
        if self.healthy:
            return "pass"
        if not self.detected:
            return "missed"
        if not self.right_wheel:
            return "wrong_wheel"
        if not self.isolated:
            return "misisolated"
        return "pass"


def generate_cases(catalogue: Catalogue, spans: Sequence[tuple[float, float]],
                   excited: Sequence[Mapping[str, tuple[float, ...]]] | None = None) -> list[Case]:
    """Every case of ``catalogue`` on logs of these spans (first, last sample time [s]): per log,
    its healthy case, then each class × magnitude × onset, in catalogue order. Onsets past a
    log's last sample are left out (they would test nothing). ``excited``: per log, the
    excited-time onsets of its classes (:meth:`CampaignRunner.excited`)."""
    cases: list[Case] = []
    for i, span in enumerate(spans):
        cases.append(Case(i, HEALTHY))
        for cls in catalogue.classes:
            cases.extend(class_cases(catalogue, cls, i, span, excited=None if excited is None else excited[i]))
    return cases


def class_cases(catalogue: Catalogue, cls: FaultClass, log: int, span: tuple[float, float],
                magnitudes: Sequence[float | None] | None = None,
                excited: Mapping[str, tuple[float, ...]] | None = None) -> list[Case]:
    """The cases of one class on one log (``magnitudes``: others than the class's own)."""
    mags = cls.magnitudes if magnitudes is None else tuple(magnitudes)
    onsets = catalogue.onsets_for(cls, span, excited)
    return [Case(log, cls.name, m, t) for m in mags for t in onsets if t < span[1]]


@dataclass
class _Loaded:
    log: Any
    healthy_replay: Any = None
    replayed: bool = False


@dataclass
class CampaignRunner:
    """Runs cases on a list of logs, keeping what one log's cases share.

    paths : the healthy logs; params : ParameterSet; cfg : VehicleConfig; settings :
    DiagnoseSettings or None; catalogue : the classes the cases name; keep : how many loaded logs
    are kept at once (cases come log by log)
    """

    paths: Sequence[str]
    params: Any
    cfg: Any
    settings: Any
    catalogue: Catalogue
    keep: int = 2
    _cache: dict[int, _Loaded] = field(default_factory=dict, repr=False)
    #: sha256 of each log read (index → digest)
    hashes: dict[int, str] = field(default_factory=dict)

    def loaded(self, i: int) -> _Loaded:
        if i not in self._cache:
            from bgfdi_cli.logs import read_log

            while len(self._cache) >= self.keep:
                self._cache.pop(next(iter(self._cache)))
            self._cache[i] = _Loaded(read_log(self.paths[i], self.cfg))
            self.hashes[i] = self._cache[i].log.provenance.sha256
        return self._cache[i]

    def span(self, i: int) -> tuple[float, float]:
        t = self.loaded(i).log.time
        return float(t[0]), float(t[-1])

    def excited(self, i: int) -> dict[str, tuple[float, ...]] | None:
        """Log ``i``'s onsets per class at the catalogue's fractions of the time the log excites
        that class (None unless the catalogue's onset basis is ``excitation``)."""
        if self.catalogue.onset_basis != "excitation":
            return None
        from bgfdi_cli.evaluation._excitation import class_onsets

        return class_onsets(self.loaded(i).log, self.catalogue.classes, self.catalogue.onset_fractions)

    def run(self, case: Case) -> CaseResult:
        """Inject (in memory), diagnose and score one case."""
        from bgfdi_cli.diagnosis import diagnose
        from bgfdi_cli.scenario import Scenario, ground_truth

        entry = self.loaded(case.log)
        log = entry.log
        if case.fault_class == HEALTHY:
            d = diagnose(log, self.params, self.settings, self.cfg)
            return _healthy_result(self.paths[case.log], d, log)
        cls = self.catalogue.class_named(case.fault_class)
        assert case.onset_s is not None
        fault = cls.fault_at(case.magnitude, case.onset_s)
        scenario = Scenario(name=f"{cls.name}@{case.onset_s:g}s", faults=(fault,), path=None, description="")
        try:
            faulty = self._inject(entry, scenario)
        except ScenarioError as exc:  # a parameter driven ≤ 0, a signal the log lacks: name the case
            raise ScenarioError(f"{cls.name} at magnitude {case.magnitude} from {case.onset_s:g} s on "
                                f"{Path(self.paths[case.log]).name}: {exc.message}",
                                self.catalogue.source) from None
        doc = ground_truth(scenario, log.time)
        doc["source"] = "injected"
        d = diagnose(faulty, self.params, self.settings, self.cfg, ground_truth=doc)
        return score_case(self.paths[case.log], d, cls.name, case.magnitude, log)

    def _inject(self, entry: _Loaded, scenario: Any) -> Any:
        from bgfdi_cli.injection import inject_log, plant_effect
        from bgfdi_cli.scenario import plant_trajectories

        log = entry.log
        counts = {"motor_angle": self.cfg.sensors.motor_counts_per_rev,
                  "wheel_angle": self.cfg.sensors.wheel_counts_per_rev}
        effect = None
        if plant_trajectories(scenario, log.time).any:
            if not entry.replayed:  # the healthy replay of this log, once
                entry.healthy_replay = plant_effect(log, self.params, scenario).healthy
                entry.replayed = True
            effect = plant_effect(log, self.params, scenario, healthy=entry.healthy_replay)
        faulty, _ = inject_log(log, self.params, scenario, encoder_counts=counts, effect=effect)
        return faulty


def _healthy_result(path: str, d: Any, log: Any) -> CaseResult:
    t = log.time
    return CaseResult(str(path), HEALTHY, "", "", None, None, None, None, None, None, None, None, (), None,
                      None, None, len(d.alarms), float(t[-1] - t[0]))


def score_case(path: str, d: Any, class_name: str, magnitude: float | None, log: Any,
               truth: Any = None, fault_index: int = 0) -> CaseResult:
    """Score a diagnosis of an injected (or simulated) log against its ground truth: the row of
    fault ``fault_index`` (in the order :func:`bgfdi_cli.diagnosis.score` gives the faults)."""
    from bgfdi_cli.diagnosis import score

    s = score(d, truth)
    fs = s.faults[fault_index]
    truth = truth if truth is not None else d.ground_truth
    tf = next(f for f in truth.faults if f.name == fs.fault and float(f.onset_s) == fs.onset_s)
    det = fs.detecting
    named = fs.isolating if fs.isolating is not None else det
    t = log.time
    return CaseResult(
        log=str(path), fault_class=class_name, fault=fs.fault, target=tf.target, kind=tf.kind, wheel=tf.wheel,
        magnitude=magnitude, onset_s=fs.onset_s, detected=fs.detected, delay_s=fs.delay_s,
        first_residual=None if det is None else f"{det.residual}_{det.wheel}", right_wheel=fs.right_wheel,
        candidates=() if det is None else tuple(det.candidates), isolated=fs.isolated, rank=fs.rank,
        n_candidates=None if named is None else len(named.candidates), false_alarms=len(s.false_alarms),
        duration_s=float(t[-1] - t[0]), estimate=fs.estimate, estimate_error=fs.estimate_error)


def truth_results(path: str, d: Any, log: Any) -> list[CaseResult]:
    """The rows of a log scored against the ground truth it carries (``evaluate --truth``): one
    per fault of the truth, or one healthy row when the truth has no fault in the log."""
    from bgfdi_cli.diagnosis import score

    truth = d.ground_truth
    faults = [f for f in truth.faults if f.in_log]
    if not faults:
        return [_healthy_result(path, d, log)]
    s = score(d, truth)
    rows = []
    for k, fs in enumerate(s.faults):
        tf = next(f for f in truth.faults if f.name == fs.fault and float(f.onset_s) == fs.onset_s)
        if not tf.in_log:
            continue
        cls = tf.name if tf.kind is None else f"{tf.name}:{tf.kind}"
        if tf.kind is None and tf.profile != "step":
            cls = f"{tf.name}:{tf.profile}"
        mag = tf.fields.get("rate" if tf.profile == "ramp" else ("gain" if tf.kind == "gain" else "value"))
        rows.append(score_case(path, d, cls, None if mag is None else float(mag), log, truth, k))
    return rows


def log_name(path: str) -> str:
    """The log's stem, as rows and gates name it (``run.csv.gz`` → ``run``)."""
    from bgfdi_cli.truth import log_stem

    return log_stem(Path(path))

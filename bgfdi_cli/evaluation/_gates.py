"""CI gates: ``--require 'tdr>=0.95'`` — a tiny expression language over metrics.json names.

Grammar (whitespace allowed around the operator; never ``eval``-ed)::

    gate   := [scope "."] metric op number
    scope  := a fault class (``R_rl``, ``current_fr:bias``), an FSM column (``current_fr``: all
              its classes), or a healthy log's stem (``normal``: its false alarms)
    metric := a name of metrics.json (``tdr``, ``delay_p90_s``, ``false_alarms`` …)
    op     := "<=" | ">=" | "==" | "!=" | "<" | ">"
    number := a decimal number (``0.95``, ``5``, ``1e-3``)

Without a scope the metric is the campaign's (``metrics.overall``). A gate holds when the metric
exists, has a value (a delay of a class with no detection has none: the gate fails) and the
comparison is true.
"""

from __future__ import annotations

import math
import operator
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from bgfdi_cli.errors import BgfdiError

_OPS: dict[str, Callable[[float, float], bool]] = {
    "<=": operator.le, ">=": operator.ge, "==": operator.eq, "!=": operator.ne, "<": operator.lt, ">": operator.gt,
}
_GATE = re.compile(
    r"^\s*(?:(?P<scope>[A-Za-z_][\w:-]*)\.)?(?P<metric>[a-z_][a-z0-9_]*)\s*"
    r"(?P<op><=|>=|==|!=|<|>)\s*(?P<num>[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*$")


class GateError(BgfdiError):
    """A ``--require`` expression that does not parse or names no metric (exit 2)."""


@dataclass(frozen=True)
class Gate:
    """A parsed gate: ``scope`` (None: overall), ``metric``, ``op``, ``threshold``; ``text`` as given."""

    text: str
    scope: str | None
    metric: str
    op: str
    threshold: float

    def value(self, metrics: Mapping[str, Any]) -> Any:
        """The metric's value in a ``metrics`` block (:func:`campaign_metrics`); KeyError when absent."""
        if self.scope is None:
            return metrics["overall"][self.metric]
        for block in ("classes", "faults", "logs"):
            if self.scope in metrics.get(block, {}):
                return metrics[block][self.scope][self.metric]
        raise KeyError(self.scope)

    def check(self, metrics: Mapping[str, Any]) -> GateResult:
        """Evaluate the gate on a ``metrics`` block."""
        try:
            v = self.value(metrics)
        except KeyError:
            where = "the campaign" if self.scope is None else repr(self.scope)
            return GateResult(self, None, False, f"{self.text}: no metric {self.metric!r} for {where}")
        if v is None or isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            return GateResult(self, None, False, f"{self.text}: {self.metric} has no value (no case to compute it on)")
        ok = _OPS[self.op](float(v), self.threshold)
        return GateResult(self, v, ok, f"{self.text}: {self.metric} = {v:g}" + ("" if ok else " (failed)"))


@dataclass(frozen=True)
class GateResult:
    gate: Gate
    value: Any
    passed: bool
    message: str

    def to_json(self) -> dict[str, Any]:
        return {"gate": self.gate.text, "value": self.value, "passed": self.passed, "message": self.message}


def parse_gate(text: str, known_metrics: tuple[str, ...] | None = None) -> Gate:
    """Parse ``[scope.]metric OP number``; :class:`GateError` naming the expression when it does not
    parse, or (given ``known_metrics``) when the metric is no metric of metrics.json."""
    m = _GATE.match(text)
    if m is None:
        raise GateError(f"--require {text!r}: expected [SCOPE.]METRIC OP NUMBER with OP one of "
                        "<= >= == != < > (e.g. 'tdr>=0.95', 'R_rl.delay_p90_s<=5')")
    metric = m["metric"]
    if known_metrics is not None and metric not in known_metrics:
        raise GateError(f"--require {text!r}: unknown metric {metric!r} (one of {', '.join(known_metrics)})")
    threshold = float(m["num"])
    return Gate(text.strip(), m["scope"], metric, m["op"], threshold)


def check_gates(gates: tuple[Gate, ...], metrics: Mapping[str, Any]) -> list[GateResult]:
    """Every gate on ``metrics``, in the order given."""
    return [g.check(metrics) for g in gates]

"""Several faults at once: the minimal diagnoses of an alarm pattern (minimal hitting sets).

Each residual in alarm is a *conflict*: at least one of the faults that enter it (its FSM column)
is present. A diagnosis is a set of faults meeting every conflict; a minimal one has no proper
subset that does (de Kleer's GDE, Reiter's hitting sets). They are listed fewest faults first.
"""

from __future__ import annotations

from collections.abc import Iterable
from itertools import combinations

from bgfdi_cli.isolation._fsm import FaultSignatureMatrix


def conflicts(fsm: FaultSignatureMatrix, pattern: Iterable[str]) -> tuple[frozenset[str], ...]:
    """One conflict per residual of ``pattern`` (in the FSM's residual order): the faults whose
    signature contains it."""
    pat = set(pattern)
    out = []
    for r in fsm.residuals:
        if r in pat:
            out.append(frozenset(f for f in fsm.faults if r in fsm.signature(f)))
    return tuple(out)


def minimal_hitting_sets(sets: Iterable[frozenset[str]], order: Iterable[str], max_size: int = 3) -> tuple[tuple[str, ...], ...]:
    """The minimal hitting sets of ``sets`` with at most ``max_size`` members, fewest first, each
    in ``order`` (the FSM's fault order) and the sets of one size in that order too."""
    sets = [s for s in sets]
    rank = {f: i for i, f in enumerate(order)}
    universe = sorted(set().union(*sets) if sets else set(), key=lambda f: rank.get(f, len(rank)))
    if not sets:
        return ()
    found: list[frozenset[str]] = []
    out: list[tuple[str, ...]] = []
    for k in range(1, max_size + 1):
        for combo in combinations(universe, k):
            c = frozenset(combo)
            if any(f <= c for f in found):
                continue  # a smaller diagnosis is inside: not minimal
            if all(c & s for s in sets):
                found.append(c)
                out.append(combo)
    return tuple(out)


def minimal_diagnoses(fsm: FaultSignatureMatrix, pattern: Iterable[str], max_size: int = 3) -> tuple[tuple[str, ...], ...]:
    """The minimal diagnoses of an alarm pattern, fewest faults first (:func:`minimal_hitting_sets`
    of its :func:`conflicts`)."""
    return minimal_hitting_sets(conflicts(fsm, pattern), fsm.faults, max_size)

"""``bgfdi_cli.residuals.warm_up``: after it, every compiled kernel the engine runs has its
signature for the engine's dtypes (float64 arrays), and it prints nothing."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

#: the engine's compiled kernels: (module, name) → the signatures it runs them with
F8C1 = "array(float64, 1d, C)"
F8C2 = "array(float64, 2d, C)"
B1C1 = "array(bool, 1d, C)"
GAUSSIAN = {
    ("bgfdi_cli.filters.gaussian", "_conv_sym"): [[F8C1, F8C1, "float64", "float64", "float64"]],
    ("bgfdi_cli.residuals._combine", "_combine"): [
        [F8C1, F8C1, F8C1, f"UniTuple({F8C1} x {m})", F8C1, F8C1, B1C1, "float64", F8C1, F8C1, F8C1,
         "float64", "float64"] for m in (4, 3)],  # r1, r2: four linear terms; r3: three and the tire term
    # μ(λ) (bgfdi_cli.model.tire.mu) is compiled into it: its own dispatcher is never called
    ("bgfdi_cli.residuals._tire", "_torque_terms"): [[F8C2, F8C2, F8C1, F8C1, *["float64"] * 6, F8C2]],
}
#: the Gaussian's fused two-order pass of long kernels (r1's 4σ filter at 1 kHz)
PAIR = {("bgfdi_cli.filters.gaussian", "_conv_pair"): [[F8C1, F8C1, F8C1, *["float64"] * 6]]}
LEVANT = {("bgfdi_cli.filters.super_twisting", "levant2"): [[F8C2, "float64", F8C1]]}

_CHILD = r"""
import importlib, json, sys
from bgfdi_cli.residuals import warm_up
result = warm_up(*sys.argv[1:])
sigs = {}
for mod, name in json.loads(sys.stdin.read()):
    disp = getattr(importlib.import_module(mod), name)
    sigs[f"{mod}:{name}"] = sorted([str(t) for t in s] for s in disp.signatures)
print("---")
print(json.dumps({"result": repr(result), "signatures": sigs}))
"""


def _warm_up_in_a_fresh_process(*args: str) -> dict:
    kernels = [*GAUSSIAN, *PAIR, *LEVANT]
    cp = subprocess.run([sys.executable, "-c", _CHILD, *args], input=json.dumps(kernels), capture_output=True,
                        text=True, check=False, timeout=300)
    assert cp.returncode == 0, cp.stderr
    assert cp.stderr == "", cp.stderr  # no warning, no message
    head, _, doc = cp.stdout.partition("---\n")
    assert head == "", f"warm_up printed {head!r}"
    return json.loads(doc)


def _assert_compiled(sigs: dict, want: dict) -> None:
    for (mod, name), expected in want.items():
        got = sigs[f"{mod}:{name}"]
        for e in expected:
            assert e in got, (name, got)


@pytest.mark.slow
def test_warm_up_compiles_every_kernel_of_the_default_engine_quietly():
    doc = _warm_up_in_a_fresh_process()
    assert doc["result"] == "None"
    _assert_compiled(doc["signatures"], {**GAUSSIAN, **PAIR})
    # Levant's differentiator runs only with the super-twisting option
    assert doc["signatures"]["bgfdi_cli.filters.super_twisting:levant2"] == []


@pytest.mark.slow
def test_warm_up_of_the_super_twisting_option_loads_levant():
    doc = _warm_up_in_a_fresh_process("super-twisting")
    _assert_compiled(doc["signatures"], {**GAUSSIAN, **LEVANT})


def test_warm_up_in_process_returns_nothing_and_prints_nothing(capfd):
    from bgfdi_cli.residuals import warm_up

    assert warm_up() is None
    out, err = capfd.readouterr()
    assert out == "" and err == ""

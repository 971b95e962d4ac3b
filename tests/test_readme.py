"""The README's examples run, and what it says the CLI does is what the CLI does.

Every shell example of README.md that starts with ``bgfdi `` (indented or fenced code blocks,
``\\`` continuations joined, ``# comments`` dropped, globs expanded as a shell would) is run for
real with ``python -m bgfdi_cli`` in a copy of ``sample_logs/`` and ``configs/`` under a temporary
directory, so every relative output path lands there and nothing is written into the checkout.
Each one must exit with the documented code — 0, or 1 for a diagnosis (``diagnose``, ``inject
--diagnose``) of a log whose ground truth holds a fault — and write the documented files.

Examples that use a file written by an earlier example (``-p params.toml``) run it first; each
example runs at most once per test process (module-level cache), so under pytest-xdist a worker
repeats only the examples it needs.

The rest compares the README with the commands' own option tables, the parameter-file and
scenario-file formats, the fault signature matrix, the shipped files and the repository layout.
The exit-code table and ``make demo`` are checked in test_readme_contract.py.
"""

from __future__ import annotations

import gzip
import importlib
import json
import logging
import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import click
import pytest
from _support.readme import DIAGNOSE_FILES, README_TEXT, ROOT, sections
from click.testing import CliRunner

from bgfdi_cli import WHEELS
from bgfdi_cli.cli import COMMANDS
from bgfdi_cli.cli import main as bgfdi_main

#: shipped inputs the examples may read; copied into the example directory
SHIPPED = ("sample_logs", "configs")
#: 2,000 s is 1970-01-01T00:33:20Z: the parameter file must carry exactly this created_utc
SOURCE_DATE_EPOCH = "2000"
LOG_SUFFIXES = (".csv.gz", ".csv.zst", ".csv", ".mcap")


# ----------------------------------------------------------------------------------------------
# parsing the README


@dataclass(frozen=True)
class Example:
    """One ``bgfdi ...`` command line of the README."""

    line: int  # 1-based line of README.md where it starts
    text: str  # as written (continuations joined)
    argv: tuple[str, ...]  # shlex-split, without the leading "bgfdi"; globs not yet expanded

    @property
    def id(self) -> str:
        return f"L{self.line}-{' '.join(self.argv[:1])}"


def code_lines(text: str) -> Iterator[tuple[int, str]]:
    """(line number, content) of every line inside a fenced or an indented (4-space) code block."""
    in_fence = False
    prev_blank = True
    in_indented = False
    for no, raw in enumerate(text.splitlines(), start=1):
        if raw.lstrip().startswith("```"):
            in_fence = not in_fence
            in_indented = False
            prev_blank = False
            continue
        if in_fence:
            yield no, raw
            continue
        blank = not raw.strip()
        if raw.startswith("    ") and (in_indented or prev_blank):
            in_indented = True
            yield no, raw[4:]
        elif not blank:
            in_indented = False
        prev_blank = blank


def readme_examples(text: str = README_TEXT) -> list[Example]:
    """Every shell example starting with ``bgfdi `` (``$ `` prompts stripped, ``\\`` joined)."""
    out: list[Example] = []
    pending: tuple[int, str] | None = None
    for no, content in code_lines(text):
        s = content.strip()
        if pending is not None:
            start, acc = pending
            acc = acc + " " + s
        elif s.removeprefix("$ ").startswith("bgfdi "):
            start, acc = no, s.removeprefix("$ ")
        else:
            continue
        if acc.endswith("\\"):
            pending = (start, acc[:-1].rstrip())
            continue
        pending = None
        argv = shlex.split(acc, comments=True)
        assert argv[0] == "bgfdi"
        out.append(Example(start, acc, tuple(argv[1:])))
    assert pending is None, "README: a continued example line at the end of a code block"
    return out


EXAMPLES = readme_examples()


def command(name: str) -> click.Command:
    return importlib.import_module(f"bgfdi_cli.cli.{COMMANDS[name]}").command


def params_of(cmd: click.Command) -> list[click.Parameter]:
    """A command's parameters; a group's (``bgfdi config``) with those of its sub-commands."""
    subs = list(cmd.commands.values()) if isinstance(cmd, click.Group) else []
    return [*cmd.params, *(p for sub in subs for p in sub.params)]


def option(cmd: click.Command, opt: str) -> click.Parameter:
    for p in params_of(cmd):
        if opt in p.opts or opt in p.secondary_opts:
            return p
    raise AssertionError(f"README names {opt}, which `bgfdi {cmd.name}` does not have")


@dataclass
class Parsed:
    """An example's arguments, parsed with the command's own click option table."""

    positionals: list[str] = field(default_factory=list)
    options: dict[str, Any] = field(default_factory=dict)  # param name → value | list | True


def parse_args(cmd: click.Command, argv: list[str]) -> Parsed:
    """Split argv into the command's options and positionals (no type conversion)."""
    res = Parsed()
    if isinstance(cmd, click.Group) and argv and argv[0] in cmd.commands:  # `config init ...`
        return parse_args(cmd.commands[argv[0]], argv[1:])
    it = iter(argv)
    for tok in it:
        if tok.startswith("-") and len(tok) > 1:
            name, eq, val = tok.partition("=")
            p = option(cmd, name)
            assert isinstance(p, click.Option)
            if p.is_flag:
                res.options[p.name] = True
                continue
            value = val if eq else next(it)
            if p.multiple:
                res.options.setdefault(p.name, []).append(value)
            else:
                res.options[p.name] = value
        else:
            res.positionals.append(tok)
    return res


def log_stem(path: str) -> str:
    name = Path(path).name
    for suf in LOG_SUFFIXES:
        if name.endswith(suf):
            return name[: -len(suf)]
    return Path(path).stem


def truth_of(log: Path) -> dict[str, Any]:
    """The ground truth beside a log (every log a diagnosis example reads must have one)."""
    p = log.with_name(log_stem(str(log)) + ".truth.json")
    assert p.is_file(), f"{log.name}: no ground truth beside it to say whether it is faulty"
    return json.loads(p.read_text(encoding="utf-8"))


# ----------------------------------------------------------------------------------------------
# running the examples


@dataclass
class Run:
    example: Example
    argv: list[str]  # globs expanded
    parsed: Parsed
    proc: subprocess.CompletedProcess[str]
    cwd: Path


_RUNS: dict[Example, Run] = {}


def _expand(arg: str, cwd: Path) -> list[str]:
    if not any(c in arg for c in "*?["):
        return [arg]
    hits = sorted(str(p.relative_to(cwd)) for p in cwd.glob(arg))
    assert hits, f"README glob {arg} matches no shipped file"
    return hits


def _outputs(ex: Example) -> set[str]:
    """Relative paths an example writes (as spelled in its arguments)."""
    p = parse_args(command(ex.argv[0]), list(ex.argv[1:]))
    keys = ("output", "out_dir", "out_path", "report_path", "diagnose_dir", "plot_path")
    return {os.path.normpath(p.options[k]) for k in keys if k in p.options}


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A directory with copies of the shipped inputs, where every example runs."""
    d = tmp_path_factory.mktemp("readme")
    for name in SHIPPED:
        shutil.copytree(ROOT / name, d / name)
    return d


def run_example(ex: Example, cwd: Path) -> Run:
    """Run one example (after the earlier examples that write a file it uses), once."""
    if ex in _RUNS and _RUNS[ex].cwd == cwd:
        return _RUNS[ex]
    needs = {os.path.normpath(a) for a in ex.argv[1:]} - _outputs(ex)
    for dep in EXAMPLES[: EXAMPLES.index(ex)]:
        if _outputs(dep) & needs:
            run_example(dep, cwd)
    argv = [a for tok in ex.argv for a in _expand(tok, cwd)]
    parsed = parse_args(command(argv[0]), argv[1:])
    for out in _outputs(ex):
        assert not Path(out).is_absolute() and not out.startswith(".."), (
            f"README example writes outside the working directory: {out}")
    env = dict(os.environ, SOURCE_DATE_EPOCH=SOURCE_DATE_EPOCH)
    proc = subprocess.run([sys.executable, "-m", "bgfdi_cli", *argv], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)
    _RUNS[ex] = run = Run(ex, argv, parsed, proc, cwd)
    return run


def expected_exit(run: Run) -> int:
    """The README's exit code for this example: 1 when a diagnosis meets a fault, else 0."""
    cmd, o = run.argv[0], run.parsed.options
    if o.get("exit_zero"):
        return 0
    if cmd == "diagnose":
        faulty = [bool(truth_of(run.cwd / log).get("faults")) for log in run.parsed.positionals]
        return int(any(faulty))
    if cmd == "inject" and "diagnose_dir" in o:
        if "scenario_path" in o:
            sc = tomllib.loads((run.cwd / o["scenario_path"]).read_text(encoding="utf-8"))
            if sc.get("fault"):
                return 1
        return int(bool(o.get("faults")))
    return 0


def expected_files(run: Run) -> list[Path]:
    """The files the README says this example writes."""
    cmd, o, cwd = run.argv[0], run.parsed.options, run.cwd
    files: list[Path] = []

    def diagnosis(d: Path) -> None:
        names = DIAGNOSE_FILES if o.get("no_report") else (*DIAGNOSE_FILES, "report.pdf")
        files.extend(d / n for n in names)

    if cmd == "identify":
        files.append(cwd / o["output"])
        if "report_path" in o:
            files.append(cwd / o["report_path"])
    elif cmd == "diagnose":
        logs = run.parsed.positionals
        out = cwd / o["out_dir"]
        for log in logs:  # one sub-folder per log when several are given
            diagnosis(out if len(logs) == 1 else out / log_stem(log))
    elif cmd in ("inject", "simulate"):
        out = cwd / o["out_path" if cmd == "inject" else "output"]
        files += [out, out.with_name(log_stem(str(out)) + ".truth.json")]
        if "diagnose_dir" in o:
            diagnosis(cwd / o["diagnose_dir"])
        if "plot_path" in o:
            files.append(cwd / o["plot_path"])
    return files


def test_readme_has_examples_of_every_command() -> None:
    assert {ex.argv[0] for ex in EXAMPLES} == set(COMMANDS)
    assert len(EXAMPLES) >= len(COMMANDS)


# ----------------------------------------------------------------------------------------------
# the outputs look as the README says


def _fenced(text: str, first: str) -> str:
    """The body of the fenced block whose first line starts with ``first``."""
    for m in re.finditer(r"^```\w*\n(.*?)^```", text, flags=re.M | re.S):
        if m.group(1).startswith(first):
            return m.group(1)
    raise AssertionError(f"README: no fenced block starting with {first!r}")


def check_parameter_file(run: Run) -> None:
    """The identify example's file has the README's sections and keys; created_utc from SDE."""
    doc = tomllib.loads((run.cwd / run.parsed.options["output"]).read_text(encoding="utf-8"))
    block = _fenced(README_TEXT, "[meta]")
    documented = dict(re.findall(r"^\[([\w.]+)\]\s*#\s*(.*)$", block, flags=re.M))
    chain = {"L", "R", "ke", "Je", "fe", "K", "Js", "fs"}
    # section → keys its README comment names, which the file must hold (exactly, for wheels)
    expect: dict[str, tuple[set[str], bool]] = {
        "meta": ({"method", "created_utc"}, False),
        "vehicle": ({"N", "rho", "rho_min", "mass", "track"}, False),
        "vehicle.delta": ({"Fx", "rho", "speed_uncertainty"}, False),
        "wheel.rl": (chain | {"rho"}, True),  # rho because the example has a road drive
        "wheel.rl.delta": (chain | {"rho"}, True),
        "wheel.rl.unstructured": ({"w1", "w2", "w3"}, True),
    }
    assert list(documented) == list(expect)
    for section, (keys, exact) in expect.items():
        words = set(re.findall(r"\w+", documented[section]))
        if section != "wheel.rl.delta":  # "same keys (+ rho)"
            assert keys <= words, f"README [{section}] comment does not name {keys - words}"
        for w in WHEELS if ".rl" in section else (None,):
            name = section.replace(".rl", f".{w}") if w else section
            node: Any = doc
            for part in name.split("."):
                assert part in node, f"parameter file lacks [{name}] (README: [{section}])"
                node = node[part]
            have = {k for k, v in node.items() if not isinstance(v, dict | list)}
            assert (have == keys) if exact else (keys <= have), (name, have, keys)
    assert "same keys (+ rho)" in documented["wheel.rl.delta"]
    assert all({"path", "sha256"} <= set(src) for src in doc["meta"]["sources"])
    assert doc["meta"]["version"] and doc["meta"]["tool"] == "bgfdi"
    assert doc["meta"]["created_utc"] == "1970-01-01T00:33:20Z"  # SOURCE_DATE_EPOCH=2000
    # "δ̄ρ comes from `rho`/`rho_min` (3.6 % for the reference vehicle)"
    pct = float(re.search(r"comes from `rho`/`rho_min` \(([\d.]+) %", README_TEXT).group(1))
    v = doc["vehicle"]
    assert 1 - v["rho_min"] / v["rho"] == pytest.approx(pct / 100, abs=5e-4)
    assert doc["vehicle"]["delta"]["rho"] == pytest.approx(1 - v["rho_min"] / v["rho"])


def check_diagnosis(run: Run) -> None:
    """alarms.csv/.parquet columns, summary.json keys, residuals.parquet columns and metadata."""
    out = run.cwd / run.parsed.options["out_dir"]
    table = sections()["`bgfdi diagnose` — residuals, alarms, isolation, report"]
    cols = re.search(r"one row per alarm episode: `([^`]+)`", table).group(1)
    header = (out / "alarms.csv").read_text(encoding="utf-8").splitlines()[0]
    epoch = "start_utc" in json.loads((out / "summary.json").read_text(encoding="utf-8"))["log"]
    # "a last column `start_utc` … when the time base is an epoch"
    assert "a last column `start_utc`" in table
    assert header == cols.replace(" ", "") + (",start_utc" if epoch else "")
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["verdict"] in ("healthy", "fault")
    assert {"verdict", "alarms", "unavailable", "masked"} <= set(summary)
    faulty = bool(truth_of(run.cwd / run.parsed.positionals[0]).get("faults"))
    assert summary["verdict"] == ("fault" if faulty else "healthy")
    assert bool(summary["alarms"]) == faulty
    for a in summary["alarms"]:  # candidates ;-separated fault names of the alarm's wheel
        assert all(c.endswith("_" + a["wheel"]) or c in ("speed", "yaw_rate")
                   for c in a["candidates"].split(";"))
    import pyarrow.parquet as pq

    names = pq.read_schema(out / "residuals.parquet").names
    want = {"time", *(f"{x}{k}_{w}" for x in "ra" for k in (1, 2, 3) for w in WHEELS)}
    assert want <= set(names)
    # "units and provenance in the schema metadata"
    meta = json.loads(pq.read_schema(out / "residuals.parquet").metadata[b"bgfdi"])
    assert meta["units"]["r1"] == "V" and meta["units"]["time"] == "s"
    assert {"log", "params", "tool"} <= set(meta)
    assert pq.read_schema(out / "alarms.parquet").names == cols.replace(" ", "").split(",")


def check_inject_csv(run: Run) -> None:
    """The output keeps the input's format: the same CSV columns."""
    src, dst = run.cwd / run.parsed.positionals[0], run.cwd / run.parsed.options["out_path"]
    with gzip.open(src, "rt") as a, gzip.open(dst, "rt") as b:
        assert a.readline() == b.readline()


def check_inject_mcap(run: Run) -> None:
    """The scenario is recorded in the MCAP metadata."""
    from mcap.reader import make_reader

    with open(run.cwd / run.parsed.options["out_path"], "rb") as f:
        meta = [m.metadata for m in make_reader(f).iter_metadata() if m.name == "bgfdi.scenario"]
    sc = tomllib.loads((run.cwd / run.parsed.options["scenario_path"]).read_text(encoding="utf-8"))
    assert any(m.get("name") == sc["name"] for m in meta), meta


def check_exit_zero_hid_an_alarm(run: Run) -> None:
    """--exit-zero had something to hide: a fault verdict in at least one log."""
    out = run.cwd / run.parsed.options["out_dir"]
    verdicts = [json.loads(p.read_text(encoding="utf-8"))["verdict"]
                for p in sorted(out.rglob("summary.json"))]
    assert "fault" in verdicts, verdicts


def check_prints(run: Run) -> None:
    assert run.proc.stdout.strip(), "printed nothing"


def _opt(run: Run | Example, name: str) -> Any:
    if isinstance(run, Example):
        return parse_args(command(run.argv[0]), list(run.argv[1:])).options.get(name)
    return run.parsed.options.get(name)


#: content checks of the README's claims about an example's output: (applies to?, check)
CHECKS: dict[str, tuple[Any, Any]] = {
    "parameter file": (lambda e: e.argv[0] == "identify", check_parameter_file),
    "diagnosis files": (lambda e: e.argv[0] == "diagnose" and "*" not in " ".join(e.argv)
                        and len(parse_args(command("diagnose"), list(e.argv[1:])).positionals) == 1,
                        check_diagnosis),
    "--exit-zero": (lambda e: e.argv[0] == "diagnose" and _opt(e, "exit_zero"), check_exit_zero_hid_an_alarm),
    "inject CSV": (lambda e: e.argv[0] == "inject" and str(_opt(e, "out_path")).endswith(".csv.gz"),
                   check_inject_csv),
    "inject MCAP": (lambda e: e.argv[0] == "inject" and str(_opt(e, "out_path")).endswith(".mcap")
                    and _opt(e, "scenario_path"), check_inject_mcap),
    "prints": (lambda e: e.argv[0] in ("inspect", "fsm"), check_prints),
}


def test_every_content_check_has_an_example() -> None:
    for name, (applies, _) in CHECKS.items():
        assert any(applies(ex) for ex in EXAMPLES), f"no README example for the {name} check"


@pytest.mark.slow
@pytest.mark.parametrize("ex", EXAMPLES, ids=[e.id for e in EXAMPLES])
def test_readme_example_runs(ex: Example, workdir: Path) -> None:
    """The example exits as documented, writes the documented files, and they look as said."""
    run = run_example(ex, workdir)
    want = expected_exit(run)
    assert run.proc.returncode == want, (
        f"README line {ex.line}: `bgfdi {ex.text}` exited {run.proc.returncode}, the README says "
        f"{want}\n{run.proc.stderr[-2000:]}")
    missing = [str(p.relative_to(workdir)) for p in expected_files(run) if not p.is_file()]
    assert not missing, f"README line {ex.line}: `bgfdi {ex.text}` did not write {missing}"
    for name, (applies, check) in CHECKS.items():
        if applies(ex):
            try:
                check(run)
            except AssertionError as exc:
                raise AssertionError(f"README line {ex.line}, {name}: {exc}") from exc


# ----------------------------------------------------------------------------------------------
# --help and the README's claims about the CLI


def test_every_command_help() -> None:
    """``bgfdi --help`` (the real entry point) lists the README's commands; each --help works."""
    top = subprocess.run([sys.executable, "-m", "bgfdi_cli", "--help"], capture_output=True,
                         text=True, timeout=120)
    assert top.returncode == 0, top.stderr
    listed = set(re.findall(r"^  (\w+)  ", top.stdout.split("Commands:")[1], flags=re.M))
    documented = set()
    for head in sections():
        documented |= set(re.findall(r"`bgfdi (\w+)`", head))
    assert listed == set(COMMANDS) == documented
    runner = CliRunner()
    logger = logging.getLogger("bgfdi")  # the group installs a handler on the runner's stderr
    saved = logger.handlers[:], logger.level, logger.propagate
    try:
        _check_helps(runner)
    finally:
        logger.handlers[:], logger.level, logger.propagate = saved[0], saved[1], saved[2]


def _check_helps(runner: CliRunner) -> None:
    for name in sorted(COMMANDS):
        res = runner.invoke(bgfdi_main, [name, "--help"], catch_exceptions=False)
        assert res.exit_code == 0, res.output
        assert res.output.startswith("Usage:") and f" {name} " in res.output.splitlines()[0]
        for p in command(name).params:
            if isinstance(p, click.Option) and not p.hidden:  # hidden: old spellings kept as aliases
                assert p.opts[-1] in res.output, f"`bgfdi {name} --help` does not show {p.opts}"


def test_global_options() -> None:
    line = re.search(r"Global options: (.*)\.$", README_TEXT, flags=re.M).group(1)
    opts = {o for span in re.findall(r"`([^`]+)`", line) for o in span.split("/")}
    have = {o for p in bgfdi_main.params for o in p.opts}
    assert opts and opts <= have
    assert have - opts <= {"-h", "--help"}


_OPT = re.compile(r"(?<![\w-])(--?[A-Za-z][\w-]*)")


def test_options_named_in_the_readme_exist() -> None:
    """Every option a command's section names exists there, with the stated choices/defaults."""
    checked = 0
    for head, body in sections().items():
        names = re.findall(r"`bgfdi (\w+)`", head)
        if not names:
            continue
        cmds = [command(n) for n in names]
        # code: each example's options were parsed with its own command's table when it ran;
        # here the prose and the example lines alike must name options of the section's commands
        for span in re.findall(r"`([^`]+)`", body) + [ex.text for ex in EXAMPLES if ex.argv[0] in names]:
            for opt in _OPT.findall(span):
                assert any(opt in p.opts for c in cmds for p in params_of(c)), (
                    f"README section {head!r} names {opt}, which {names} lack")
                checked += 1
            m = re.fullmatch(r"(--[\w-]+) ([\w-]+(?:\|[\w-]+)+)", span)
            if m:  # `--method ls|rls|gradient`
                p = next(p for c in cmds for p in params_of(c) if m.group(1) in p.opts)
                assert isinstance(p.type, click.Choice)
                assert set(m.group(2).split("|")) == set(p.type.choices)
                checked += 1
        for opt, val in re.findall(r"`(--[\w-]+)` \(([\d.]+) s\)", body):  # `--persistence` (0.2 s)
            p = next(p for c in cmds for p in params_of(c) if opt in p.opts)
            assert p.default == pytest.approx(float(val))
            checked += 1
    assert checked >= 20
    # simulate: "a speed controller (one common voltage by default)"
    assert "(one common voltage by default)" in README_TEXT
    assert option(command("simulate"), "--controller").default == "common"


def test_command_option_pairs_anywhere() -> None:
    """`diagnose -p`, `bgfdi inject --diagnose`, `--config` (every command that reads a log)."""
    pairs = re.findall(r"`(?:bgfdi )?(\w+) ((?:--?[\w-]+ ?)+)`", README_TEXT)
    pairs = [(c, o) for c, o in pairs if c in COMMANDS]
    assert len(pairs) >= 4
    for cmd, opts in pairs:
        for o in opts.split():
            option(command(cmd), o)
    assert "`--config my_vehicle.toml`" in README_TEXT
    for name in COMMANDS:
        if name != "fsm":
            option(command(name), "--config")


def test_scenario_file_block_is_a_shipped_scenario(tmp_path: Path) -> None:
    from bgfdi_cli import scenario as sc

    block = _fenced(README_TEXT, "name =")
    p = tmp_path / "readme.toml"
    p.write_text(block, encoding="utf-8")
    doc = sc.load_scenario(p)
    shipped = sc.load_scenario(ROOT / "configs" / "scenarios" / f"{doc.name}.toml")
    assert doc.faults == shipped.faults
    targets = re.search(r'^target = .*#(.*)$', block, flags=re.M).group(1)
    assert targets.replace("|", " ").split() == [
        *sc.PARAMETER_TARGETS, *sc.FORCE_TARGETS, *sc.SENSOR_TARGETS]
    profiles = re.search(r'^profile = .*#(.*)$', block, flags=re.M).group(1)
    assert profiles.replace("|", " ").split() == list(sc.PROFILES)
    kinds = re.search(r"Sensor faults add `kind = (.*)`", README_TEXT).group(1)
    assert [k.strip(' "') for k in kinds.split("|")] == list(sc.SENSOR_KINDS)
    inject = sections()["`bgfdi inject` — what would this fault look like on my vehicle?"]
    listed = re.search(r"Sensor faults \(([^)]*)\)", inject).group(1)
    assert re.findall(r"`(\w+)`", listed) == list(sc.SENSOR_KINDS)


def test_fault_signature_prose_matches_the_fsm() -> None:
    from bgfdi_cli.isolation import build_fsm, split_fault

    fsm = build_fsm()
    para = re.search(r"Fault signature matrix \(derived from the ARRs; `bgfdi fsm`\): (.*?)\n\n",
                     README_TEXT, flags=re.S).group(1)
    said: dict[str, set[str]] = {}
    for part in para.replace("\n", " ").split(";"):
        lhs, _, rhs = part.partition("→")
        residuals = set(re.findall(r"r[123]", rhs))
        for target in re.findall(r"`([^`]+)`", lhs):
            for t in target.split(","):
                said[t.strip()] = residuals
    for target, residuals in said.items():
        if target in ("speed", "yaw_rate"):  # "r3 of every wheel"
            assert set(fsm.signature(target)) == {f"{r}_{w}" for r in residuals for w in WHEELS}
        else:
            for w in WHEELS:
                assert set(fsm.signature(f"{target}_{w}")) == {f"{r}_{w}" for r in residuals}, target
    every = {split_fault(f)[0] for f in fsm.faults}
    assert every == set(said), "the README's FSM paragraph must name every fault target"


def test_repository_layout_and_entry_point() -> None:
    layout = sections(level="##")["Repository layout"]
    paths = re.findall(r"^\| `([^`]+)` \|", layout, flags=re.M)
    assert len(paths) >= 10
    for p in paths:
        assert (ROOT / p).exists(), f"README layout names {p}, which does not exist"
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["scripts"]
    mod, _, attr = scripts["bgfdi"].partition(":")
    assert getattr(importlib.import_module(mod), attr) is bgfdi_main
    assert "`.venv/bin/bgfdi`" in README_TEXT


def test_signal_names_csv_header_and_mcap_topics() -> None:
    """The "Signals" names are the shipped CSV header; the MCAP topics and fields are as said."""
    formats = sections(level="##")["File formats"]
    para = re.search(r"\*\*Signals\*\*(.*?)\n\n", formats, flags=re.S).group(1)
    names: list[str] = []
    for n in re.findall(r"`([\w<>]+)`", para):
        names += [n.replace("<w>", w) for w in WHEELS] if "<w>" in n else [n]
    with gzip.open(ROOT / "sample_logs" / "normal.csv.gz", "rt", encoding="utf-8") as f:
        header = f.readline().strip().split(",")
    assert sorted(header) == sorted(names)
    mcap_para = re.search(r"\*\*MCAP\*\*(.*?)\n\n", formats, flags=re.S).group(1).replace("\n", " ")
    m = re.search(r"Topics `/traction/<w>` with fields `([^`]+)`, and `/vehicle/state` with `([^`]+)`",
                  mcap_para)
    want = {f"/traction/{w}": set(m.group(1).split(", ")) for w in WHEELS}
    want["/vehicle/state"] = set(m.group(2).split(", "))
    from mcap.reader import make_reader

    seen: dict[str, set[str]] = {}
    with open(ROOT / "sample_logs" / "normal.mcap", "rb") as f:
        for schema, channel, msg in make_reader(f).iter_messages():
            if channel.topic not in seen:
                assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
                seen[channel.topic] = set(json.loads(msg.data))
            if len(seen) == len(want):
                break
    assert seen == want

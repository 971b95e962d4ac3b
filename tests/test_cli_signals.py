"""Signals (docs/design.md §7), in real processes: Ctrl-C exits 130 and SIGTERM 143 at the next
safe point, with no temporary file left behind; the same signal again ends the command at once,
removing its temporary files too; ``-j`` workers follow a signal sent to the command alone; an
interrupt a library wraps in its own error is still an interrupt."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _support.logs import synthetic_log
from click.testing import CliRunner

from bgfdi_cli.cli import main
from bgfdi_cli.logs import write_log

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")

# runs the real command; only loads the simulation kernel from numba's cache before its first call
# (which is what the command does anyway) and then announces, in a marker file, that the compiled
# code is about to run: a signal sent after the marker arrives while it runs
_KERNEL_MARKER = """
import sys
from pathlib import Path
import numba
from bgfdi_cli.simulation import _kernel
real = _kernel.integrate
def integrate(*args):
    real.compile(tuple(numba.typeof(a) for a in args))
    Path(sys.argv[1]).write_text("in the kernel")
    return real(*args)
_kernel.integrate = integrate
from bgfdi_cli.cli import main
main(sys.argv[2:], prog_name="bgfdi")
"""


def _start(args: list[str]) -> subprocess.Popen:
    # SIGINT as a terminal delivers it, even when the test runner ignores it
    return subprocess.Popen([sys.executable, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for(proc: subprocess.Popen, found, timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    while not found():
        if proc.poll() is not None:
            pytest.fail(f"the command ended before the signal: {proc.returncode} {proc.communicate()}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            pytest.fail("the command did not reach the point to interrupt")
        time.sleep(0.005)


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")) if folder.exists() else []


@pytest.mark.slow
def test_sigint_in_the_simulation_kernel_exits_130(tmp_path):
    """A signal while numba's compiled code runs (and calls back into Python) is only recorded:
    the command stops at its next checkpoint after the kernel, writing nothing."""
    marker, out = tmp_path / "marker", tmp_path / "o"
    proc = _start(["-c", _KERNEL_MARKER, str(marker), "simulate", "--duration", "60",
                   "-o", str(out / "s.csv.gz")])
    _wait_for(proc, marker.exists)
    time.sleep(0.05)  # inside the compiled kernel (about 0.5 s for 60 s of drive)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err == "bgfdi: interrupted\n"
    assert _files(out) == []


@pytest.mark.slow
def test_sigterm_while_writing_a_log_removes_the_temporary_file(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    # -q: no progress line (a slow machine prints one per step after 5 s); the interrupt is still said
    proc = _start(["-m", "bgfdi_cli", "-q", "simulate", "--duration", "120", "-o", str(out / "s.csv.gz")])
    # the log's own temporary file (~1.5 s of writing), not the truth's brief one after it
    _wait_for(proc, lambda: any(p.name.endswith(".tmp") for p in out.iterdir())
              and not (out / "s.csv.gz").exists())
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert err == "bgfdi: terminated\n"
    assert _files(out) == []


@pytest.mark.slow
def test_sigterm_while_diagnosing_removes_the_temporary_folder(tmp_path):
    log = tmp_path / "l.csv"
    write_log(synthetic_log(n=20_000), log)
    out = tmp_path / "o"
    proc = _start(["-m", "bgfdi_cli", "diagnose", str(log), "-o", str(out)])
    _wait_for(proc, lambda: out.exists() and any(p.name.startswith(".bgfdi-") for p in out.iterdir()))
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert err == "bgfdi: terminated\n"
    assert _files(out) == []


def _numba_wrapped_interrupt(*args, **kwargs):
    try:
        raise KeyboardInterrupt
    except KeyboardInterrupt:  # what numba's dispatcher raises when a callback was interrupted
        raise SystemError("CPUDispatcher(<function integrate>) returned a result with an "
                          "exception set") from None


def test_interrupt_wrapped_by_numba_is_130_not_an_internal_error(monkeypatch, tmp_path):
    import bgfdi_cli.logs

    log = tmp_path / "l.csv"
    write_log(synthetic_log(n=100), log)
    monkeypatch.setattr(bgfdi_cli.logs, "read_log", _numba_wrapped_interrupt)
    res = CliRunner().invoke(main, ["inspect", str(log)])
    assert res.exit_code == 130
    assert res.stderr == "bgfdi: interrupted\n"


def test_signal_handlers_are_restored_after_a_command(tmp_path):
    log = tmp_path / "l.csv"
    write_log(synthetic_log(n=100), log)
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    assert CliRunner().invoke(main, ["-q", "inspect", str(log)]).exit_code == 0
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


@pytest.mark.slow
def test_a_forked_child_has_the_default_handlers_and_no_temporary_files(tmp_path):
    """A child forked while a command records signals starts afresh: SIGTERM kills it as before
    (until a pool's worker opts in with cancel.follow), and the parent's temporary files are not
    its own to remove."""
    tmp = tmp_path / "parent.tmp"
    code = ("import os, signal, sys, time\n"
            "from bgfdi_cli import cancel\n"
            "with cancel.handling_signals():\n"
            "    cancel.register(sys.argv[1])\n"
            "    open(sys.argv[1], 'w').close()\n"
            "    pid = os.fork()\n"
            "    if pid == 0:\n"
            "        cancel.cleanup()\n"  # the child's registry is empty: the file stays
            "        time.sleep(30); os._exit(0)\n"
            "    time.sleep(0.2); os.kill(pid, signal.SIGTERM)\n"
            "    print(os.waitpid(pid, 0)[1], os.path.exists(sys.argv[1]))\n")
    res = subprocess.run([sys.executable, "-c", code, str(tmp)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    status, kept = res.stdout.split()
    assert os.WIFSIGNALED(int(status)) and os.WTERMSIG(int(status)) == signal.SIGTERM
    assert kept == "True"
    assert not tmp.exists()  # the parent's registry, emptied when its block ended


# runs the real command with read_log replaced by a long step that never reaches a checkpoint
# (as a long native call would), after it created a temporary file of the command's own
_STUCK = """
import sys, time
from pathlib import Path
import bgfdi_cli.logs
from bgfdi_cli import cancel
def stuck(path, cfg=None, **kw):
    tmp = Path(sys.argv[1]) / ".bgfdi-stuck.tmp"
    tmp.write_text("partial")
    cancel.register(tmp)
    Path(sys.argv[1], "marker").write_text("stuck")
    while True:
        time.sleep(0.01)
bgfdi_cli.logs.read_log = stuck
from bgfdi_cli.cli import main
main(sys.argv[2:], prog_name="bgfdi")
"""


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "code", "said"), [(signal.SIGINT, 130, "interrupted"),
                                                   (signal.SIGTERM, 143, "terminated")])
def test_the_same_signal_twice_ends_at_once_and_cleans_up(tmp_path, sig, code, said):
    log = tmp_path / "l.csv"
    write_log(synthetic_log(n=100), log)
    work = tmp_path / "w"
    work.mkdir()
    proc = _start(["-c", _STUCK, str(work), "inspect", str(log)])
    _wait_for(proc, (work / "marker").exists)
    proc.send_signal(sig)
    time.sleep(0.3)
    assert proc.poll() is None, "one signal only asks to stop at the next checkpoint"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == code, err
    assert err == f"bgfdi: {said}\n"
    assert _files(work) == ["marker"]  # the registered temporary file is gone


@pytest.mark.slow
def test_jobs_stop_when_only_the_command_is_signalled(tmp_path):
    """SIGINT to the command's process alone (not its group): the workers follow it through the
    shared flag, the logs queued to them are skipped, exit 130, nothing half-written."""
    logs = []
    for k in range(6):
        p = tmp_path / f"l{k}.csv"
        write_log(synthetic_log(n=60_000, seed=k), p)
        logs.append(str(p))
    out = tmp_path / "out"
    # -q: no progress line (one every 5 s on a slow machine); the interrupt is still said
    proc = _start(["-m", "bgfdi_cli", "-q", "diagnose", *logs, "-j", "2", "--no-report", "-o", str(out)])
    _wait_for(proc, lambda: bool(list(out.glob("*/summary.json"))))
    proc.send_signal(signal.SIGINT)
    t_int = time.monotonic()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err == "bgfdi: interrupted\n"
    assert time.monotonic() - t_int < 10.0
    done = list(out.glob("*/summary.json"))
    assert 1 <= len(done) < 6
    assert not list(out.rglob(".*")), "temporary files left behind"
    assert all(any(d.iterdir()) for d in out.iterdir()), "an empty folder left behind"

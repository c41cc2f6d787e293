"""Ctrl-C at any moment of ``mountopt``'s run (issue 26, class 9): during the imports
and the model build of the start-up as during the solve, exit status 130 and one line
``mountopt: error: interrupted`` on stderr, no traceback.

The installed console script (``mountopt = "mountopt.__main__:run"``) and ``python -m
mountopt`` run as subprocesses and get SIGINT, as from a terminal's Ctrl-C, after
several delays. A subprocess started from a background job inherits SIGINT ignored,
so each child restores the default disposition first (``preexec_fn``), as a terminal's
foreground process has it; the delays below the child's own start-up time (the
interpreter, before any mountopt code runs: nothing can handle a signal there) are
raised to it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from cli_checks import one_line_error
from mountopt.cli import main

SCRIPT = Path(sys.executable).with_name("mountopt")
#: Several seconds of imports, model build and solve (measured 3.3-4.4 s on 2 cores).
COMMAND = ["periodic", "--engine", "inline4-transverse"]
#: A long run: 400 periodic solves after the start-up (tens of seconds: the SIGINT at
#: 3 s falls inside the solves on any machine).
LONG_COMMAND = ["periodic", "--speed-rpm", "1000:6000:400"]
DELAYS_S = (0.05, 0.2, 0.5, 1.0)


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def interrupt(argv: list[str], delay: float, cwd: Path) -> tuple[int, str, float]:
    """Start ``argv``, send SIGINT after ``delay`` s (the child must still be running),
    return (exit status, stderr, seconds from the signal to the exit)."""
    proc = subprocess.Popen(argv, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=_default_sigint)
    try:
        time.sleep(delay)
        assert proc.poll() is None, f"{argv} ended before the SIGINT at {delay} s"
        proc.send_signal(signal.SIGINT)
        sent = time.monotonic()
        _, stderr = proc.communicate(timeout=60)
        return proc.returncode, stderr, time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


@pytest.fixture(scope="module")
def startup_s(tmp_path_factory) -> float:
    """How long the interpreter takes to reach mountopt's entry (``import
    mountopt.__main__``): before that no mountopt code can catch a Ctrl-C."""
    cwd = tmp_path_factory.mktemp("startup")
    t0 = time.monotonic()
    subprocess.run([sys.executable, "-c", "import mountopt.__main__"], cwd=cwd, check=True)
    return time.monotonic() - t0


def test_the_console_script_points_at_the_entry():
    assert SCRIPT.is_file(), f"{SCRIPT}: the console script is not installed"
    text = SCRIPT.read_text()
    assert "from mountopt.__main__ import run" in text, text
    # importing the entry loads neither the subcommands nor CasADi
    code = ("import sys, mountopt.__main__; print(sorted(m for m in ('casadi', 'pandas', "
            "'mountopt.cli', 'mountopt.description.engine') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]", out


@pytest.mark.parametrize("delay", DELAYS_S)
def test_ctrl_c_during_start_up_is_exit_130_without_traceback(delay, startup_s, tmp_path):
    status, stderr, took = interrupt([str(SCRIPT), *COMMAND], max(delay, 2 * startup_s),
                                     tmp_path)
    assert status == 130, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    assert stderr.strip().splitlines() == ["mountopt: error: interrupted"], stderr
    assert took < 5.0, f"exited {took:.1f} s after the SIGINT"
    assert not list(tmp_path.iterdir()), "nothing is written"


@pytest.mark.parametrize("delay", [0.1, 0.6, 3.0])
def test_ctrl_c_under_python_m_mountopt_and_during_the_solves(delay, startup_s, tmp_path):
    """``python -m mountopt`` (the same entry), and a Ctrl-C late in a long run (the
    solves), end the same way."""
    status, stderr, _ = interrupt([sys.executable, "-m", "mountopt", *LONG_COMMAND],
                                  max(delay, 2 * startup_s), tmp_path)
    assert status == 130, stderr
    assert "Traceback" not in stderr
    assert stderr.strip().splitlines() == ["mountopt: error: interrupted"], stderr


def test_the_entry_passes_the_exit_status_on(tmp_path):
    """Control: through the entry a good call is 0, a bad one 2 (one line), as before."""
    ok = subprocess.run([str(SCRIPT), "--version"], capture_output=True, text=True,
                        cwd=tmp_path)
    assert ok.returncode == 0 and "version" in ok.stdout, ok
    bad = subprocess.run([sys.executable, "-m", "mountopt", "periodic", "--intervals", "2"],
                         capture_output=True, text=True, cwd=tmp_path)
    assert bad.returncode == 2, bad
    assert bad.stderr.startswith("mountopt: error: --intervals = 2") and \
        len(bad.stderr.splitlines()) == 1, bad.stderr


@pytest.mark.parametrize("error", [KeyboardInterrupt(),
                                   RuntimeError("Error in Function::call for 'F' "
                                                "[MXFunction] at .../casadi: KeyboardInterrupt")])
def test_an_interrupt_inside_a_command_is_exit_130_in_process(error, monkeypatch):
    """In-process (the library call of a command raises it): 130, one line; CasADi's
    report of a Ctrl-C inside its code (a RuntimeError naming the KeyboardInterrupt)
    counts as one."""
    def interrupted(*args, **kwargs):
        raise error

    monkeypatch.setattr("mountopt.cli.engine_cmd.engine_to_toml", interrupted)
    before = signal.getsignal(signal.SIGINT)  # SIG_IGN itself under a background job
    result = CliRunner().invoke(main, ["engine", "show"])
    one_line_error(result, "interrupted", code=130)
    assert signal.getsignal(signal.SIGINT) is before, "the test process keeps its Ctrl-C"


def test_another_runtime_error_is_still_a_bug(monkeypatch):
    """Control: only an interrupt is 130; any other exception stays a bug (exit 3)."""
    def broken(*args, **kwargs):
        raise RuntimeError("something else")

    monkeypatch.setattr("mountopt.cli.engine_cmd.engine_to_toml", broken)
    result = CliRunner().invoke(main, ["engine", "show"])
    assert result.exit_code == 3 and "Traceback" in result.stderr


if os.name != "posix":  # SIGINT to a child and preexec_fn: POSIX only
    pytestmark = pytest.mark.skip("POSIX signals")

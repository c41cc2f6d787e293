"""The one progress helper (``mountopt.infra.progress``) and the options of the long commands.

The bars are drawn on a stand-in terminal (a text buffer that says it is a tty), so
the tests read exactly what a user would see.
"""

from __future__ import annotations

import io
import re
import sys

import click
import pytest

from mountopt.cli import main
from mountopt.infra.progress import COMPILING, compiling_notice, progress_bar
from mountopt.runs.sweep.runner import JIT_CHOICES, resolve_jit

LONG_COMMANDS = ("sweep", "pareto", "orders", "optimize", "simulate")


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def use_terminal(monkeypatch) -> Terminal:
    """A stand-in terminal as stderr (set in the test itself: pytest's own capture
    replaces sys.stderr again between a fixture's setup and the test)."""
    term = Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    return term


def frames(term: Terminal) -> list[str]:
    """What the bar drew, redraw by redraw (tqdm starts each with a carriage return)."""
    return [f.strip() for f in re.split(r"[\r\n]", term.getvalue()) if f.strip()]


def test_compiling_notice_until_the_first_result(monkeypatch):
    terminal = use_terminal(monkeypatch)
    bar = progress_bar(190, "sweep", compiling=True)
    assert frames(terminal)[-1].startswith(f"sweep: {COMPILING}:   0%")
    bar.update(3)
    bar.close()
    last = frames(terminal)[-1]
    assert last.startswith("sweep:   2%") and "3/190" in last and COMPILING not in last


def test_engine_time_bar_rounds_to_centiseconds(monkeypatch):
    terminal = use_terminal(monkeypatch)
    bar = progress_bar(2.9681, "simulate", engine_time=True)
    for _ in range(3):
        bar.update(0.1)  # 0.30000000000000004 s in all
    bar.close()
    assert "0.30/2.97 s engine time" in frames(terminal)[-1]


def test_no_bar_when_disabled_or_not_a_terminal(monkeypatch):
    terminal = use_terminal(monkeypatch)
    with progress_bar(5, "orders", enabled=False) as bar:
        bar.update()
    assert terminal.getvalue() == ""
    log = io.StringIO()  # a log file or a pipe: no carriage-return noise
    monkeypatch.setattr(sys, "stderr", log)
    with progress_bar(5, "orders") as bar, compiling_notice("orders"):
        bar.update()
    assert log.getvalue() == ""


def test_failed_run_erases_its_bar(monkeypatch):
    terminal = use_terminal(monkeypatch)
    with pytest.raises(RuntimeError), progress_bar(5, "pareto") as bar:
        bar.update()
        raise RuntimeError("boom")
    assert terminal.getvalue().rstrip(" ").endswith("\r"), "the line is cleared"


def test_compiling_notice_context(monkeypatch):
    terminal = use_terminal(monkeypatch)
    with compiling_notice("orders"):
        assert frames(terminal)[-1].startswith(f"orders: {COMPILING} [00:00]")


@pytest.mark.parametrize("command", LONG_COMMANDS)
def test_every_long_command_has_no_progress_and_the_same_jit_values(command):
    params = {p.name: p for p in main.commands[command].params}
    assert "--no-progress" in params["progress"].secondary_opts
    if command != "simulate":  # the transient run has no compiled variant
        jit = params["jit"]
        assert isinstance(jit.type, click.Choice)
        assert tuple(jit.type.choices) == JIT_CHOICES == ("auto", "on", "off")
        assert jit.flag_value == "on", "--jit alone means on, as it always did"


def test_jit_values():
    assert resolve_jit("on", 1) is True and resolve_jit("off", 10**6) is False
    with pytest.raises(ValueError, match="--jit = 'yes': must be one of auto, on, off"):
        resolve_jit("yes", 1)

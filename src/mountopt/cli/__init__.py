"""The ``mountopt`` command line: a thin layer, one library call per subcommand.

Each subcommand lives in its own module (``engine_cmd``, ``simulate_cmd``, ...) and
registers itself on :data:`main`. Exit status, the same for every command:

* 0: success.
* 1: the input was fine but there is no answer: a solve that did not converge
  (:class:`mountopt.errors.NotConvergedError`, :class:`NotConverged`) or a
  simulation that stalled; one line ``mountopt: error: ...`` on stderr.
* 2: bad input (:class:`mountopt.errors.MountoptInputError`, or an option the parser
  rejects): one line ``mountopt: error: ...`` on stderr, before any work starts.
* 3: a bug in mountopt: any other exception, shown with its traceback.
* 130: interrupted (Ctrl-C, SIGINT): one line ``mountopt: error: interrupted``, no
  traceback; the same during start-up (imports, :mod:`mountopt.__main__`).

Before a command runs, :class:`_Command` refuses a call whose output file is one of
its inputs or another of its outputs (:func:`mountopt.cli.common.check_file_collisions`,
from the parameters' types: every command gets it).
"""

from __future__ import annotations

import importlib
import sys
import traceback
from typing import NoReturn

import click

from mountopt.errors import MountoptInputError, NotConvergedError

SUBCOMMAND_MODULES = (
    "engine_cmd", "simulate_cmd", "periodic_cmd", "optimize_cmd", "sweep_cmd",
    "pareto_cmd", "plot_cmd", "pressure_cmd", "orders_cmd", "robust_cmd", "modes_cmd",
    "static_cmd", "draw_cmd", "mount_cmd",
)

#: Exit status of a bug (an exception that is neither bad input nor a failed solve).
EXIT_BUG = 3
#: Exit status of an interrupt (Ctrl-C): 128 + SIGINT, as a shell reports it.
EXIT_INTERRUPTED = 130


class Interrupted(Exception):
    """A Ctrl-C inside a command, passed up past click (which would make it an
    ``Abort`` and print a blank line) to :meth:`_Group.main`: exit status 130."""


def is_interrupt(err: BaseException) -> bool:
    """A Ctrl-C, also as CasADi reports one that arrived inside its own code (a
    ``RuntimeError`` whose text names the ``KeyboardInterrupt``)."""
    return isinstance(err, KeyboardInterrupt | Interrupted) or (
        isinstance(err, RuntimeError) and "KeyboardInterrupt" in str(err))


class _Command(click.Command):
    """Every mountopt command: after parsing, before any work, refuse an output file
    that is an input or another output of the same call (one line, exit 2)."""

    def invoke(self, ctx: click.Context):
        from mountopt.cli.common import check_file_collisions

        check_file_collisions(ctx)
        return super().invoke(ctx)


class NotConverged(click.ClickException):
    """A solve that did not converge: exit status 1, message on one line."""

    exit_code = 1

    def show(self, file=None) -> None:
        error_line(self.format_message())


def error_line(message: str) -> None:
    """Print ``mountopt: error: <message>`` as exactly one line on stderr."""
    text = " ".join(str(message).split())
    click.echo(f"mountopt: error: {text}", err=True)


def usage_message(err: click.UsageError) -> str:
    """A click parser error as one line naming the option and the command's help."""
    from mountopt.cli.common import OptionValueError, option_name

    if isinstance(err, OptionValueError):
        msg = err.message
    elif isinstance(err, click.NoSuchOption):
        near = sorted(err.possibilities or [])
        msg = f"{err.option_name}: no such option" + (
            f"; did you mean {' or '.join(near)}?" if near else "")
    elif isinstance(err, click.BadOptionUsage) and "requires" in err.message:
        msg = f"{err.option_name}: needs a value"
    elif isinstance(err, click.MissingParameter) and err.param is not None:
        kind = "argument" if isinstance(err.param, click.Argument) else "option"
        msg = f"{option_name(err.param)}: missing (a required {kind})"
    elif isinstance(err, click.BadParameter) and err.param is not None:
        msg = f"{option_name(err.param)}: {err.message}"
    else:
        msg = err.format_message()
    where = err.ctx.command_path if err.ctx is not None else "mountopt"
    return f"{msg} (see '{where} --help')"


class _Group(click.Group):
    """A group whose sub-groups are the same kind, listing commands with their full
    one-line descriptions, and applying the exit-status rules of the module doc."""

    group_class = type  # sub-groups (engine, pressure) are _Group too
    command_class = _Command

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            raise Interrupted from None

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        rows = []
        for name in self.list_commands(ctx):
            cmd = self.get_command(ctx, name)
            if cmd is not None and not cmd.hidden:
                # The first line of the docstring, never cut to fit (click's default
                # shortens it at 45 characters).
                rows.append((name, cmd.short_help or (cmd.help or "").split("\n")[0]))
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)

    def resolve_command(self, ctx: click.Context, args: list[str]):
        name = args[0] if args else ""
        if args and self.get_command(ctx, name) is None and not name.startswith("-"):
            import difflib

            names = self.list_commands(ctx)
            near = difflib.get_close_matches(name, names, n=1)
            hint = f"did you mean {near[0]}? " if near else ""
            raise click.UsageError(f"{name}: no such command; {hint}commands: "
                                   + ", ".join(names), ctx)
        return super().resolve_command(ctx, args)

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True,
             **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, False, **extra)
        args = sys.argv[1:] if args is None else list(args)
        if not args:
            args = ["--help"]  # `mountopt` alone: the help, exit 0
        try:
            rv = super().main(args, prog_name or "mountopt", complete_var, False, **extra)
        except click.UsageError as err:  # the parser's own errors: one line
            error_line(usage_message(err))
            sys.exit(2)
        except click.ClickException as err:  # NotConverged
            err.show()
            sys.exit(err.exit_code)
        except Interrupted:
            interrupted()
        except click.Abort as err:
            if isinstance(err.__cause__, KeyboardInterrupt):  # Ctrl-C while parsing
                interrupted()
            error_line("aborted")
            sys.exit(1)
        except MountoptInputError as err:
            error_line(str(err))
            sys.exit(2)
        except NotConvergedError as err:
            error_line(str(err))
            sys.exit(1)
        except Exception as err:
            if is_interrupt(err):
                interrupted()
            # a bug: show it as one
            traceback.print_exc()
            click.echo(f"mountopt: internal error (exit status {EXIT_BUG}): this is a bug "
                       "in mountopt, not a problem with the input; please report it with "
                       "the traceback above", err=True)
            sys.exit(EXIT_BUG)
        sys.exit(rv if isinstance(rv, int) else 0)


def interrupted() -> NoReturn:
    """Ctrl-C: one line on stderr, exit status 130 (:mod:`mountopt.__main__` also
    ignores a second Ctrl-C while the process exits)."""
    error_line("interrupted")
    sys.exit(EXIT_INTERRUPTED)


@click.group("mountopt", cls=_Group,
             context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="mountopt")
def main() -> None:
    """Design engine mounts, counterweights and flywheel from engine dynamics.

    Exit status: 0 success; 1 a solve that did not converge or a stalled simulation;
    2 bad input (one line 'mountopt: error: ...'); 3 a bug in mountopt (a traceback).
    """


for _name in SUBCOMMAND_MODULES:
    try:
        importlib.import_module(f"{__name__}.{_name}")
    except ModuleNotFoundError as _err:  # a subcommand not written yet
        if _err.name != f"{__name__}.{_name}":
            raise

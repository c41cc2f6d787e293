"""What the subcommands share: option types, output-path checks, the engine options,
the optimisation option group of ``optimize`` and ``pareto`` and the spec built from it.

Every check here runs while the command line is parsed or right after the engine is
loaded, before any solve: bad input is one line ``mountopt: error: ...`` (exit 2).

Output paths (``--out``, ``--plot``): the directory must exist and be writable; mountopt
creates no directories (a typing error in a path is refused, not silently created).
No output may be a file the call reads (an input file, the ``--engine`` file or a
pressure file it names) or another output of the call: :func:`check_file_collisions`,
run for every command from the parameters' types (``file_role`` of :class:`InputFile`,
:class:`OutputFile`, :class:`EngineSource`), so a new command gets it for free.
"""

from __future__ import annotations

import contextlib
import difflib
import json
import math
import operator
import os
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any, NoReturn

import click
import numpy as np

from mountopt.description.engine import Engine, field_info, load_engine, parse_assignment
from mountopt.description.files import not_a_file
from mountopt.description.schema import range_of, unit_of
from mountopt.errors import MountoptInputError

#: Image formats of ``--plot`` (all written by matplotlib's Agg, PDF, SVG, PS backends).
PLOT_FORMATS = (".png", ".pdf", ".svg", ".eps", ".ps", ".jpg", ".jpeg")


# -- input errors from library parsers -----------------------------------------------
@contextlib.contextmanager
def input_errors() -> Iterator[None]:
    """Treat a ``ValueError`` of the enclosed *pure parsing/validation* call as bad input.

    Only around library functions whose documented contract is to raise a one-line
    ``ValueError`` for bad user input and that do no other work (``parse_values``,
    ``parse_sample``, ``make_plan``, ``resolve_free``, ``objective_terms``); once those
    raise :class:`MountoptInputError` themselves this is a no-op. Never around a solve.
    """
    try:
        yield
    except MountoptInputError:
        raise
    except ValueError as err:
        raise MountoptInputError(str(err)) from None


def grid(text: str, option: str, *, key: str | None = None, log: bool = False,
         positive: bool = False, allow_large: bool = False) -> np.ndarray:
    """A grid or list option (``A:B:N`` or ``A,B,...``), each value inside the plausible
    range of engine key ``key`` (if given), at most the sweep size limit of values
    (docs/sweeps.md; ``allow_large`` raises it)."""
    from mountopt.infra.grids import parse_values
    from mountopt.runs.sweep.plan import limit_hint, point_limit

    with input_errors():
        values = parse_values(text, option, log=log, positive=positive,
                              max_count=point_limit(allow_large), over=limit_hint(allow_large))
    if key is not None:
        for v in values:
            check_in_range(key, float(v), f"{option} = {text}")
    return values


def check_in_range(key: str, value: float, where: str) -> None:
    """``value`` inside the plausible range of engine key ``key`` (schema), else a
    one-line error starting with ``where``."""
    f = field_info(key)
    ok = math.isfinite(value)
    for meta in f.metadata:
        for attr, test in (("gt", operator.gt), ("ge", operator.ge), ("lt", operator.lt),
                           ("le", operator.le)):
            bound = getattr(meta, attr, None)
            if bound is not None and not test(value, bound):
                ok = False
    if not ok:
        unit = unit_of(f)
        unit = "" if unit in ("", "-") else f" {unit}"
        raise MountoptInputError(f"{where}: {key} = {value!r}: outside the plausible range "
                                 f"{range_of(f)}{unit}")


# -- parameter types: parser errors as one line naming the option ----------------------
class OptionValueError(click.BadParameter):
    """A rejected option value; ``message`` is the whole one-line text."""


def option_name(param: click.Parameter | None) -> str:
    """``--intervals`` for an option, ``TRACE`` for an argument."""
    if param is None:
        return "value"
    if isinstance(param, click.Argument):
        return (param.metavar or param.name.upper()).rstrip(".")
    return max(param.opts, key=len)


def refuse(value: Any, param: click.Parameter | None, what: str) -> NoReturn:
    raise OptionValueError(f"{option_name(param)} = {value}: {what}")


class Integer(click.ParamType):
    """A whole number in ``[lo, hi]``."""

    name = "integer"

    def __init__(self, lo: int | None = None, hi: int | None = None):
        self.lo, self.hi = lo, hi
        if hi is None:
            self.what = "an integer" + ("" if lo is None else f" >= {lo}")
        else:
            self.what = f"an integer from {lo} to {hi}"

    def convert(self, value, param, ctx):
        if isinstance(value, int) and not isinstance(value, bool):
            v = value
        else:
            try:
                v = int(str(value).strip())
            except ValueError:
                refuse(value, param, self.what)
        if (self.lo is not None and v < self.lo) or (self.hi is not None and v > self.hi):
            refuse(value, param, self.what)
        return v


class Number(click.ParamType):
    """A finite number in a plausible range (``gt``/``ge``/``le``), with its unit."""

    name = "number"

    def __init__(self, unit: str = "", gt: float | None = None, ge: float | None = None,
                 le: float | None = None):
        self.gt, self.ge, self.le = gt, ge, le
        parts = [f"{s} {v:g}" for s, v in ((">", gt), (">=", ge), ("<=", le))
                 if v is not None]
        self.what = ("a finite number" + (" " + " and ".join(parts) if parts else "")
                     + (f" {unit}" if unit else ""))

    def convert(self, value, param, ctx):
        try:
            v = float(value)
        except (TypeError, ValueError):
            refuse(value, param, self.what)
        if not math.isfinite(v) or (self.gt is not None and not v > self.gt) or (
                self.ge is not None and not v >= self.ge) or (
                self.le is not None and not v <= self.le):
            refuse(value, param, self.what)
        return v


class Choice(click.Choice):
    """``click.Choice`` whose error is one line: the allowed names and the nearest."""

    def convert(self, value, param, ctx):
        if value in self.choices:
            return value
        near = difflib.get_close_matches(str(value), list(self.choices), n=1)
        hint = f" (did you mean {near[0]}?)" if near else ""
        refuse(value, param, "one of " + ", ".join(self.choices) + hint)


class OutputFile(click.ParamType):
    """A file to write: checked when the command line is parsed (see the module doc)."""

    name = "file"
    file_role = "output"

    def __init__(self, suffixes: Sequence[str] | None = None):
        self.suffixes = tuple(suffixes) if suffixes else None

    def convert(self, value, param, ctx):
        check_output_path(str(value), option_name(param), self.suffixes)
        return str(value)


def check_output_path(path: str, option: str, suffixes: Sequence[str] | None = None
                      ) -> None:
    """Raise a one-line :class:`MountoptInputError` unless ``path`` can be written.

    Refused: an empty name, a directory, a path under a regular file, a directory that
    does not exist (none is created), one that is not writable, an existing read-only
    file, and (with ``suffixes``) any other extension than those listed.
    """
    where = f"{option} = {path}"
    if not path.strip():
        raise MountoptInputError(f"{option} = '': give a file name")
    p = Path(path)
    if p.is_dir():
        raise MountoptInputError(f"{where}: is a directory; give a file name")
    if suffixes is not None and p.suffix.lower() not in suffixes:
        what = f"format {p.suffix!r} not supported" if p.suffix else "no file extension"
        allowed = ", ".join(suffixes[:-1]) + " or " + suffixes[-1] if len(suffixes) > 1 \
            else suffixes[0]
        raise MountoptInputError(f"{where}: {what}; must end with {allowed}")
    parent = p.parent
    for up in [parent, *parent.parents]:
        if up.exists() and not up.is_dir():
            raise MountoptInputError(f"{where}: {str(up)!r} is a file, not a directory")
        if up.exists():
            break
    if not parent.is_dir():
        raise MountoptInputError(f"{where}: directory {str(parent)!r} does not exist "
                                 "(mountopt creates no directories)")
    if p.exists():
        if not p.is_file():
            raise MountoptInputError(f"{where}: exists and is not a regular file")
        if not os.access(p, os.W_OK):
            raise MountoptInputError(f"{where}: the existing file is not writable")
    elif not os.access(parent, os.W_OK | os.X_OK):
        raise MountoptInputError(f"{where}: directory {str(parent)!r} is not writable")


def plot_path(**kw: Any) -> OutputFile:
    """``--plot FILE``: an output path with an image extension of :data:`PLOT_FORMATS`."""
    return OutputFile(PLOT_FORMATS, **kw)


class InputFile(click.ParamType):
    """An existing, readable regular file (a trace, a table)."""

    name = "file"
    file_role = "input"

    def convert(self, value, param, ctx):
        check_input_file(str(value), option_name(param))
        return str(value)


def check_input_file(path: str, name: str) -> None:
    p = Path(path)
    where = f"{name} = {path}"
    problem = not_a_file(p)
    if problem:
        raise MountoptInputError(f"{where}: {problem}")
    if not os.access(p, os.R_OK):
        raise MountoptInputError(f"{where}: not readable (permission denied)")


class EngineSource(click.ParamType):
    """``--engine FILE|NAME``: a built-in engine name or an engine TOML file, passed on
    as given (:func:`mountopt.description.engine.load_engine` checks it, with its own message).
    The file and the pressure files it names are inputs of the call
    (:func:`engine_files`)."""

    name = "file|name"
    file_role = "input"

    def convert(self, value, param, ctx):
        return str(value)

    def files(self, value: str | None, param: click.Parameter, ctx: click.Context
              ) -> list[tuple[str, str]]:
        return engine_files(value, ctx.params.get("assignments") or ())


# -- no output over an input or another output ----------------------------------------
def engine_files(source: str | None, assignments: Sequence[str] = ()
                 ) -> list[tuple[str, str]]:
    """``(what, path)`` of the files an engine reads: its TOML file (unless built in)
    and the existing pressure files it names (``gas.file``, ``gas.traces[i].file``,
    ``--set gas.file=...``), resolved as :func:`~mountopt.description.engine.load_engine` resolves
    them. Only what is cheap to know: a file that does not parse gives what it can (the
    command reports the error itself, before writing anything)."""
    import tomllib
    from importlib import resources

    from mountopt.description.engine import BUILTIN_ENGINES, DEFAULT_ENGINE

    found: list[tuple[str, str]] = []
    try:
        if source is None or source in BUILTIN_ENGINES:
            name = DEFAULT_ENGINE if source is None else source
            text = (resources.files("mountopt.data") / f"{name}.toml").read_text()
            base = Path.cwd()  # a built-in engine's relative gas.file: here first
        else:
            found.append(("--engine", source))
            text = Path(source).read_text(encoding="utf-8-sig")
            base = Path(source).parent
        data = tomllib.loads(text)
    except (OSError, UnicodeError, tomllib.TOMLDecodeError):
        return found
    gas = data.get("gas") if isinstance(data.get("gas"), dict) else {}
    names = {"gas.file": gas.get("file")}
    traces = gas.get("traces")
    for i, entry in enumerate(traces if isinstance(traces, list) else []):
        if isinstance(entry, dict):
            names[f"gas.traces[{i}].file"] = entry.get("file")
    for text in assignments:
        with contextlib.suppress(MountoptInputError):  # reported by the command
            key, value = parse_assignment(text)
            if key == "gas.file":
                names[key] = value
    for key, name in names.items():
        if isinstance(name, str) and name.strip():
            path = Path(name) if Path(name).is_absolute() else base / name
            if path.is_file():
                found.append((f"{key} of the engine", str(path)))
    return found


def call_files(ctx: click.Context) -> tuple[list[tuple[str, str]], list[tuple[str, str]]]:
    """``(inputs, outputs)`` of a parsed call, each ``(option, path)``: every parameter
    whose type has a ``file_role`` (``"input"`` or ``"output"``), one entry per value
    (``nargs=-1`` and ``multiple`` too), defaults included; a type with a ``files``
    method names its files itself (the ``--engine`` file and what it reads)."""
    inputs: list[tuple[str, str]] = []
    outputs: list[tuple[str, str]] = []
    for param in ctx.command.params:
        role = getattr(param.type, "file_role", None)
        value = ctx.params.get(param.name) if param.name else None
        if role is None:
            continue
        if hasattr(param.type, "files"):
            named = param.type.files(value, param, ctx)
        else:
            values = value if isinstance(value, tuple | list) else (value,)
            label = option_name(param)
            if isinstance(param, click.Argument):  # DATASHEET.csv, TRACE...: DATASHEET
                label = label.split(".")[0]
            named = [(label, str(v)) for v in values if v is not None]
        (outputs if role == "output" else inputs).extend(named)
    return inputs, outputs


def same_file(a: str | Path, b: str | Path) -> bool:
    """``a`` and ``b`` name one file: the same resolved path (``./x``, ``x``,
    ``d/../x`` and a symlink to ``x`` are one), or one existing file (a hard link)."""
    pa, pb = Path(a), Path(b)
    try:
        if pa.resolve() == pb.resolve():
            return True
        return pa.exists() and pb.exists() and os.path.samefile(pa, pb)
    except (OSError, RuntimeError):  # a symlink loop: check_output_path refuses it
        return False


def check_file_collisions(ctx: click.Context) -> None:
    """Refuse (one line naming both options and the path) an output of the call that is
    one of its inputs or another of its outputs, before any work: writing it would
    destroy the input, or the first output. A resumable command reopening its own
    ``--out`` is not a collision (that table is an output only)."""
    inputs, outputs = call_files(ctx)
    for i, (option, path) in enumerate(outputs):
        for other, other_path in inputs:
            if same_file(path, other_path):
                also = "" if other_path == path else f" ({other_path})"
                raise MountoptInputError(
                    f"{option} = {path}: is the input {other}{also}; writing it would "
                    "destroy the input: give another file name")
        for other, other_path in outputs[:i]:
            if same_file(path, other_path):
                also = "" if other_path == path else f" ({other_path})"
                raise MountoptInputError(
                    f"{option} = {path}: the same file as {other}{also}; give each "
                    "output its own file name")


# -- engine selection ---------------------------------------------------------------
def engine_options(f: Callable) -> Callable:
    """Add ``--engine FILE|NAME`` and repeatable ``--set section.key=value``."""
    f = click.option("--set", "assignments", multiple=True, metavar="SECTION.KEY=VALUE",
                     help="Override one engine value (repeatable), e.g. mounts.k=5e5.")(f)
    f = click.option("--engine", "engine_source", type=EngineSource(), default=None,
                     metavar="FILE|NAME",
                     help="Engine TOML file or built-in name (default karabulut2012).")(f)
    return f


def resolve_engine(engine_source: str | None, assignments: tuple[str, ...]) -> Engine:
    """The engine named on the command line with every ``--set`` applied.

    Warnings about what the model cannot represent for this engine go to stderr.
    """
    overrides = dict(parse_assignment(a) for a in assignments)
    engine = load_engine(engine_source, overrides)
    for text in layout_warnings(engine):
        click.echo(f"mountopt: warning: {text}", err=True)
    return engine


def warn_at_speeds(engine: Engine, speeds_rpm) -> bool:
    """Print what each of the engine's kinds holds back at these speeds (r/min) as
    ``mountopt: warning: ...`` lines on stderr (e.g. speeds outside the pressure
    traces); True if anything was printed."""
    texts = [t for kind in engine.parts for t in kind.speed_warnings(engine, speeds_rpm)]
    for text in texts:
        click.echo(f"mountopt: warning: {text}", err=True)
    return bool(texts)


def layout_warnings(engine: Engine) -> list[str]:
    """What the model cannot represent for this engine (each kind's warnings, e.g. the
    planar model's rocking couple of pins out of phase; docs/model.md)."""
    return [w for kind in engine.parts for w in kind.warnings(engine)]


def speeds_option(text: str | None, engine: Engine, option: str = "--speed-rpm",
                  allow_large: bool = False) -> list[float]:
    """``--speed-rpm`` values (r/min) inside the plausible range of
    ``operation.speed_rpm``; the engine's own speed if not given."""
    if text is None:
        return [float(engine.operation.speed_rpm)]
    return grid(text, option, key="operation.speed_rpm", positive=True,
                allow_large=allow_large).tolist()


def echo_json(data: dict) -> None:
    click.echo(json.dumps(data, indent=2, allow_nan=False))


# -- metric names (docs/metrics.md), without a solve ----------------------------------
def engine_metrics(engine: Engine) -> dict:
    """The registry's metrics of ``engine``'s model (:mod:`mountopt.metrics`), known
    without a solve: what targets, constraints and objectives may name."""
    from mountopt.metrics import metrics_for
    from mountopt.model import engine_signals

    signals, vectors = engine_signals(engine)
    return metrics_for(signals, vectors)


def optimiser_metrics(engine: Engine) -> list[str]:
    """Metric names an optimisation target or constraint may use for this engine."""
    return list(engine_metrics(engine))


def upper_bound_only(name: str, engine: Engine) -> bool:
    """Metrics the NLP writes as epigraphs (max/min): minimised or bounded above only."""
    metric = engine_metrics(engine).get(name)
    return metric is not None and metric.bound == "upper"


def check_metric(name: str, allowed: list[str], option: str, text: str | None = None
                 ) -> str:
    """``name`` if it is one of ``allowed``, else one line with the nearest names."""
    if name in allowed:
        return name
    near = difflib.get_close_matches(name, allowed, n=3, cutoff=0.5)
    hint = ("nearest: " + ", ".join(near)) if near else (
        "allowed: " + ", ".join(n for n in allowed if "_order_" not in n)
        + ", <signal>_order_<n>")
    raise MountoptInputError(f"{option} {text or name}: unknown metric {name!r}; {hint} "
                             "(docs/metrics.md)")


# -- the optimisation option group of optimize and pareto ------------------------------
def _spec_default(name: str) -> Any:
    from mountopt.design import OptimizationSpec

    for f in fields(OptimizationSpec):
        if f.name == name:
            return f.default_factory() if callable(f.default_factory) else f.default
    raise KeyError(name)


def _show(value: Any) -> str:
    """A default as typed on the command line: ``k,c``, ``0.05:0.5``, ``none``."""
    if isinstance(value, list):
        return ",".join(str(v) for v in value)
    if isinstance(value, tuple):
        return ":".join(f"{v:g}" for v in value)
    return "none" if value is None else str(value)


def optimization_options(f: Callable) -> Callable:
    """The options ``optimize`` and ``pareto`` share, with the engine options; their
    defaults are :class:`~mountopt.design.OptimizationSpec`'s (not restated)."""
    from mountopt.metrics import FORCE_METRICS

    d = _spec_default
    opts = [
        click.option("--force-metric", type=Choice(list(FORCE_METRICS)), default=None,
                     help="Measure of the transmitted force F_A + F_B "
                          f"[default: {d('force_metric')}]."),
        click.option("--free", default=None, metavar="NAME[,NAME...]",
                     help="Design variables: aliases k,c,k_a,c_a,k_b,c_b,cw_mass,cw_angle,"
                          "flywheel,spacing,k_lat,c_lat,height or engine keys "
                          "[default: flywheel for min-speed-fluctuation, k,c otherwise]."),
        click.option("--bound", "bounds", multiple=True, metavar="KEY=LO:HI",
                     help="Bounds of a free variable (repeatable), inside the key's "
                          "plausible range (docs/engine_format.md)."),
        click.option("--speed-rpm", default=None, metavar="RPM[,RPM...]",
                     help="Operating speed(s), r/min [default: operation.speed_rpm]."),
        click.option("--aggregate", type=Choice(["max", "sum"]), default=None,
                     help="Combine several speeds: worst case (max) or sum "
                          f"[default: {d('aggregate')}]."),
        click.option("--max-fluctuation", default=None, metavar="FRACTION|baseline|none",
                     help="Speed fluctuation limit, a fraction in (0, 10], 'baseline' "
                          f"(the baseline design's) or 'none' [default: "
                          f"{_show(d('max_fluctuation'))}]."),
        click.option("--max-static-roll", default=None, metavar="RAD|none",
                     help="Static roll limit under the load, rad in (0, 1], or 'none' "
                          f"[default: {_show(d('max_static_roll'))}]."),
        click.option("--max-static-bounce", default=None, metavar="M|none",
                     help="Static bounce limit under the load, m in (0, 1], or 'none' "
                          f"[default: {_show(d('max_static_bounce'))}]."),
        click.option("--isolation/--no-isolation", default=None,
                     help="Block natural frequencies <= lowest excitation / sqrt(2) "
                          f"[default: {'on' if d('isolation') else 'off'}]."),
        click.option("--damping-ratio", default=None, metavar="LO:HI|none",
                     help="Bounds of the block modes' damping ratios, 0 <= LO < HI <= 10, "
                          f"or 'none' [default: {_show(d('damping_ratio'))}]."),
        click.option("--constraint", "constraints", multiple=True, metavar="NAME<=VALUE",
                     help="Bound any metric at every operating point (repeatable), e.g. "
                          "speed_fluctuation<=0.05; NAME from docs/metrics.md."),
        click.option("--intervals", type=Integer(4, 2000), default=None,
                     help="Collocation mesh intervals, 4..2000 (default from "
                          "docs/periodic.md)."),
        click.option("--jit", type=Choice(["auto", "on", "off"]), default="off",
                     show_default=True, is_flag=False, flag_value="on",
                     help="Compile the per-point derivative code with the C compiler "
                          "(cached on disk: a few seconds once, then faster solves; auto: "
                          "with several starts or speeds; --jit alone: on)."),
    ]
    for opt in reversed(opts):
        f = opt(f)
    return engine_options(f)


#: Names of the shared options as they reach the command function.
OPTIMIZATION_PARAMS = ("force_metric", "free", "bounds", "speed_rpm", "aggregate",
                       "max_fluctuation", "max_static_roll", "max_static_bounce",
                       "isolation", "damping_ratio", "constraints", "intervals", "jit",
                       "engine_source", "assignments")


def _limit(text: str | None, option: str, name: str, hi: float, baseline: bool = False):
    if text is None:
        return _spec_default(name)
    if text.strip().lower() == "none":
        return None
    if baseline and text.strip().lower() == "baseline":
        return "baseline"
    what = f"a number in (0, {hi:g}]" + (", 'baseline'" if baseline else "") + " or 'none'"
    try:
        value = float(text)
    except ValueError:
        raise MountoptInputError(f"{option} = {text}: {what}") from None
    if not (math.isfinite(value) and 0 < value <= hi):
        raise MountoptInputError(f"{option} = {text}: {what}")
    return value


def parse_constraint(text: str, allowed: list[str], engine: Engine
                     ) -> tuple[str, str, float]:
    """``NAME<=VALUE`` or ``NAME>=VALUE`` with a known metric and a finite value."""
    m = re.fullmatch(r"\s*([\w.]+)\s*(<=|>=)\s*(\S+)\s*", text)
    if not m:
        raise MountoptInputError(f"--constraint {text}: must be NAME<=VALUE or "
                                 "NAME>=VALUE, e.g. speed_fluctuation<=0.05")
    name, sense, raw = m.groups()
    check_metric(name, allowed, "--constraint", text)
    from mountopt.infra.grids import parse_number

    value = parse_number(raw, "--constraint", text)
    if sense == ">=" and upper_bound_only(name, engine):
        raise MountoptInputError(f"--constraint {text}: {name} is a max/min metric; it can "
                                 "only be bounded above (<=)")
    return name, sense, value


def parse_bound(text: str, engine: Engine) -> tuple[str, tuple[float, float]]:
    """``KEY=LO:HI`` (KEY an alias or engine key): finite, LO < HI, both inside the
    key's plausible range."""
    from mountopt.design import ALIASES

    key, sep, rng = text.partition("=")
    lo_s, sep2, hi_s = rng.partition(":")
    if not sep or not sep2 or not key.strip():
        raise MountoptInputError(f"--bound {text}: must be KEY=LO:HI, e.g. "
                                 "mounts.k=1e5:1e6")
    key = ALIASES.get(key.strip(), key.strip())
    try:
        lo, hi = float(lo_s), float(hi_s)
    except ValueError:
        raise MountoptInputError(f"--bound {text}: LO and HI must be numbers") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise MountoptInputError(f"--bound {text}: LO and HI must be finite numbers")
    if not lo < hi:
        raise MountoptInputError(f"--bound {text}: LO must be less than HI")
    if key not in engine.numeric_keys() + ["mounts.k_b", "mounts.c_b"]:
        with input_errors():
            field_info(key)  # unknown key: the engine's own message
        raise MountoptInputError(f"--bound {text}: {key} is not a numeric engine value")
    for v in (lo, hi):
        check_in_range(key, v, f"--bound {text}")
    return key, (lo, hi)


def parse_weights(text: str | None) -> dict[str, float] | None:
    """``--weights force=W,block=W,fluctuation=W``: finite weights >= 0, one > 0."""
    from mountopt.design.problem import WEIGHT_TERMS

    if text is None:
        return None
    out = {}
    for item in text.split(","):
        name, sep, raw = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise MountoptInputError(f"--weights {text}: must be NAME=W,..., e.g. "
                                     "force=1,block=0.5")
        if name not in WEIGHT_TERMS:
            raise MountoptInputError(f"--weights {text}: unknown term {name!r}; allowed: "
                                     + ", ".join(WEIGHT_TERMS))
        try:
            w = float(raw)
        except ValueError:
            raise MountoptInputError(f"--weights {text}: {raw!r} is not a number") from None
        if not (math.isfinite(w) and w >= 0):
            raise MountoptInputError(f"--weights {text}: {name} must be a finite number >= 0")
        out[name] = w
    if not any(w > 0 for w in out.values()):
        raise MountoptInputError(f"--weights {text}: at least one weight must be > 0")
    return out


def check_target(target: str, allowed: list[str]) -> str:
    from mountopt.design.problem import TARGETS

    if target in TARGETS:
        return target
    if target.startswith("min:"):
        check_metric(target[4:], allowed, "--target", target)
        return target
    near = difflib.get_close_matches(target, list(TARGETS), n=1)
    hint = f" (did you mean {near[0]}?)" if near else ""
    raise MountoptInputError(f"--target = {target}: one of " + ", ".join(TARGETS)
                             + f" or min:METRIC{hint}")


def build_spec(engine: Engine, options: dict[str, Any], **extra: Any):
    """The :class:`~mountopt.design.OptimizationSpec` of the shared options (and
    ``extra`` fields such as ``target``), every value checked before any solve."""
    from mountopt.design import OptimizationSpec
    from mountopt.design.design import resolve_free
    from mountopt.design.problem import objective_terms

    allowed = optimiser_metrics(engine)
    o = options
    free = None if o["free"] is None else o["free"].split(",")
    bounds = dict(parse_bound(b, engine) for b in o["bounds"])
    zeta = _spec_default("damping_ratio")
    if o["damping_ratio"] is not None:
        zeta = parse_damping_ratio(o["damping_ratio"])
    values = {
        "free": free, "bounds": bounds,
        "speeds_rpm": speeds_option(o["speed_rpm"], engine),
        "max_fluctuation": _limit(o["max_fluctuation"], "--max-fluctuation",
                                  "max_fluctuation", 10.0, baseline=True),
        "max_static_roll": _limit(o["max_static_roll"], "--max-static-roll",
                                  "max_static_roll", 1.0),
        "max_static_bounce": _limit(o["max_static_bounce"], "--max-static-bounce",
                                    "max_static_bounce", 1.0),
        "damping_ratio": zeta,
        "constraints": [parse_constraint(c, allowed, engine) for c in o["constraints"]],
        "jit": o["jit"],
    }
    for name in ("force_metric", "aggregate", "isolation"):
        if o[name] is not None:
            values[name] = o[name]
    if "target" in extra:
        check_target(extra["target"], allowed)
    n_runs = extra.get("starts", _spec_default("starts")) * len(values["speeds_rpm"])
    values["jit"] = values["jit"] == "on" or (values["jit"] == "auto" and n_runs > 1)
    spec = OptimizationSpec(**values, **extra)
    with input_errors():  # pure checks of the library, no solve
        objective_terms(spec, engine_metrics(engine))
        resolve_free(spec.free_names, engine, spec.bounds)
    return spec


def parse_damping_ratio(text: str) -> tuple[float, float] | None:
    if text.strip().lower() == "none":
        return None
    what = "LO:HI with 0 <= LO < HI <= 10, or 'none'"
    lo_s, sep, hi_s = text.partition(":")
    try:
        lo, hi = float(lo_s), float(hi_s)
    except ValueError:
        raise MountoptInputError(f"--damping-ratio = {text}: {what}") from None
    if not sep or not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi <= 10):
        raise MountoptInputError(f"--damping-ratio = {text}: {what}")
    return (lo, hi)

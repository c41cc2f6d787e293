"""How a metric reduces sampled signals to one number, written once for two contexts.

A reduction is evaluated against a *cycle context*: the numeric one
(:class:`mountopt.metrics.numeric.NumericCycle`, numpy arrays of a solved
:class:`~mountopt.solvers.periodic.PeriodicSolution`) or the symbolic one of the design NLP
(:class:`mountopt.design.expressions.SymbolicCycle`, CasADi expressions of the
collocation unknowns). Both contexts provide the same few primitives, so the value a
sweep reports and the expression IPOPT optimises come from the same lines:

``signal(column)``
    the sampled signal (a state or model output) by its table column;
``mean(values, tag)``
    time average over the cycle, ``(1/T) sum_j w_j v_j / omega_j`` with the
    solution's own quadrature in crank angle;
``max(values, tag)``
    the largest sample (symbolic: an epigraph variable bounding every sample, tight at
    a minimiser: such metrics are *upper bounds*);
``maximum(scalars, tag)``
    the largest of a few scalars (epigraph likewise);
``time``, ``period``, ``load_torque``, ``mean_speed``
    sample times (s), cycle time T (s), load torque (N m), mean speed 4 pi / T;
``static(column)``
    the static value of a block coordinate under the load (``model.static_state``);
``ops``
    ``numpy`` or ``casadi``: ``sqrt``, ``cos``, ``sin``, ``fabs`` by the same names.

``bound`` says how an epigraph enters: ``"exact"`` (the value itself), ``"upper"``
(an upper bound, tight at a minimiser: minimise it or bound it above only) or
``"lower"``. ``square(c)`` is a smooth form of the value squared for objectives (the
mean square of an RMS, ``4 (re^2 + im^2)`` of an order amplitude), which has the
same minimiser and no square root where the value vanishes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


def _combine(*bounds: str) -> str:
    """Bound of an increasing function of children with these bounds."""
    kinds = set(bounds) - {"exact"}
    if not kinds:
        return "exact"
    if len(kinds) > 1:
        return "mixed"
    return kinds.pop()


class Reduction:
    """Base of all reductions (see the module docstring)."""

    bound = "exact"

    @property
    def signals(self) -> tuple[str, ...]:
        """Signal columns the reduction reads (it is available where all exist)."""
        return ()

    @property
    def statics(self) -> tuple[str, ...]:
        """Block coordinates whose static value it reads."""
        return ()

    def value(self, c) -> Any:
        raise NotImplementedError

    def square(self, c) -> Any:
        return self.value(c) ** 2


@dataclass(frozen=True)
class Mean(Reduction):
    """Time mean of a signal."""

    column: str

    @property
    def signals(self):
        return (self.column,)

    def value(self, c):
        return c.mean(c.signal(self.column), f"mean:{self.column}")


@dataclass(frozen=True)
class Max(Reduction):
    """Largest sample of a signal (an upper bound in the NLP)."""

    column: str
    bound = "upper"

    @property
    def signals(self):
        return (self.column,)

    def value(self, c):
        return c.max(c.signal(self.column), f"max:{self.column}")


@dataclass(frozen=True)
class Min(Reduction):
    """Smallest sample of a signal (a lower bound in the NLP)."""

    column: str
    bound = "lower"

    @property
    def signals(self):
        return (self.column,)

    def value(self, c):
        return -c.max(-c.signal(self.column), f"min:{self.column}")


@dataclass(frozen=True)
class PeakToPeak(Reduction):
    """max - min over the cycle."""

    column: str
    bound = "upper"

    @property
    def signals(self):
        return (self.column,)

    def value(self, c):
        return Max(self.column).value(c) - Min(self.column).value(c)


@dataclass(frozen=True)
class Amplitude(Reduction):
    """(max - min) / 2 over the cycle."""

    column: str
    bound = "upper"

    @property
    def signals(self):
        return (self.column,)

    def value(self, c):
        return PeakToPeak(self.column).value(c) / 2


@dataclass(frozen=True)
class Peak(Reduction):
    """max |v| over the cycle."""

    column: str
    bound = "upper"

    @property
    def signals(self):
        return (self.column,)

    def value(self, c):
        v = c.signal(self.column)
        return c.max(c.concat(v, -v), f"peak:{self.column}")


def _mean_square(c, column: str):
    v = c.signal(column)
    return c.mean((v - c.mean(v, f"mean:{column}")) ** 2, f"msq:{column}")


@dataclass(frozen=True)
class RMS(Reduction):
    """RMS of the alternating part, sqrt(<(v - <v>)^2>)."""

    column: str

    @property
    def signals(self):
        return (self.column,)

    def value(self, c):
        return c.ops.sqrt(self.square(c))

    def square(self, c):
        return _mean_square(c, self.column)


@dataclass(frozen=True)
class Order(Reduction):
    """Amplitude 2 |c_n| of engine order ``order`` (n = 2 order harmonics of the
    cycle), ``c_n = (1/T) integral v exp(-2 pi i n t / T) dt``."""

    column: str
    order: float

    @property
    def signals(self):
        return (self.column,)

    def value(self, c):
        return c.ops.sqrt(self.square(c) + c.tiny)

    def square(self, c):
        re, im = fourier(c, c.signal(self.column), self.order, self.column)
        return 4 * (re**2 + im**2)


def fourier(c, values, order: float, tag: str = ""):
    """(re, im) of ``c_n`` for engine order ``order`` (n = 2 order): the time means of
    ``v cos(2 pi n t / T)`` and ``-v sin(2 pi n t / T)``'s negative."""
    arg = 2 * 3.141592653589793 * 2 * order * c.time / c.period
    t = f"{tag}:{order:g}" if tag else ""
    return (c.mean(values * c.ops.cos(arg), f"re{t}" if t else ""),
            c.mean(values * c.ops.sin(arg), f"im{t}" if t else ""))


@dataclass(frozen=True)
class VectorRMS(Reduction):
    """sqrt of the sum of the components' mean squares (RMS of the vector's length
    about its mean)."""

    columns: tuple[str, ...]

    @property
    def signals(self):
        return self.columns

    def value(self, c):
        return c.ops.sqrt(self.square(c))

    def square(self, c):
        return sum(_mean_square(c, col) for col in self.columns)


@dataclass(frozen=True)
class VectorAmplitude(Reduction):
    """max over the cycle of |F(t) - mean F| (epigraph on the squared length)."""

    columns: tuple[str, ...]
    bound = "upper"

    @property
    def signals(self):
        return self.columns

    def value(self, c):
        return c.ops.sqrt(self.square(c))

    def square(self, c):
        sq = sum((c.signal(col) - c.mean(c.signal(col), f"mean:{col}")) ** 2
                 for col in self.columns)
        return c.max(sq, "vector:" + ",".join(self.columns))


@dataclass(frozen=True)
class Hypot(Reduction):
    """sqrt(sum of the children's squares), e.g. a point's displacement amplitude from
    its components' amplitudes."""

    parts: tuple[Reduction, ...]

    @property
    def signals(self):
        return tuple(s for r in self.parts for s in r.signals)

    @property
    def bound(self):
        return _combine(*(r.bound for r in self.parts))

    def value(self, c):
        return c.ops.sqrt(self.square(c))

    def square(self, c):
        return sum(r.value(c) ** 2 for r in self.parts)


@dataclass(frozen=True)
class Largest(Reduction):
    """The largest of several metrics (epigraph in the NLP)."""

    parts: tuple[Reduction, ...]
    bound = "upper"

    @property
    def signals(self):
        return tuple(s for r in self.parts for s in r.signals)

    def value(self, c):
        return c.maximum([r.value(c) for r in self.parts], "largest:" + repr(self.parts))


@dataclass(frozen=True)
class PerMeanSpeed(Reduction):
    """A reduction divided by the mean crank speed (e.g. the speed fluctuation)."""

    part: Reduction

    @property
    def signals(self):
        return self.part.signals

    @property
    def bound(self):
        return self.part.bound

    def value(self, c):
        return self.part.value(c) / c.mean_speed


@dataclass(frozen=True)
class Scalar(Reduction):
    """A scalar of the solution: ``"load_torque"``, ``"mean_speed"``, ``"mean_power"``
    (N m, rad/s, W)."""

    what: str

    def value(self, c):
        if self.what == "load_torque":
            return c.load_torque
        if self.what == "mean_speed":
            return c.mean_speed
        if self.what == "mean_power":
            return c.load_torque * c.mean_speed
        raise ValueError(f"Scalar({self.what!r}): unknown scalar")


@dataclass(frozen=True)
class Scaled(Reduction):
    """A reduction times a positive constant (unit conversion)."""

    part: Reduction
    factor: float

    @property
    def signals(self):
        return self.part.signals

    @property
    def statics(self):
        return self.part.statics

    @property
    def bound(self):
        return self.part.bound

    def value(self, c):
        return self.factor * self.part.value(c)


@dataclass(frozen=True)
class StaticMagnitude(Reduction):
    """|static value| of a block coordinate under the load torque's reaction."""

    column: str

    @property
    def statics(self):
        return (self.column,)

    def value(self, c):
        return c.ops.sqrt(self.square(c))

    def square(self, c):
        return c.static(self.column) ** 2

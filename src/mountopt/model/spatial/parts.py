"""What a source and a receiver contribute to the rigid-body model: the written
contract between :mod:`.assemble` and the source and receiver kinds.

The rigid body's coordinates are ``q = (theta, t, rho, q_r)``: the source's phase
angle ``theta`` (the crank angle relative to the block for the crank train; an
excitation's absolute phase for prescribed loads), the translation ``t`` of the frame
origin and the attitude ``rho`` of the powertrain, and the receiver's own coordinates
``q_r`` (none for rigid ground). Lagrange's equations are assembled from every part's
moving bodies (``points`` and ``spins``, :mod:`.inertia`), the mounts' potential and
dissipation (between the powertrain point and the receiver's point the mount sits on)
and every part's generalised forces.

A source may close its equations with a loop of its own over the accelerations (the
crank train's skirt friction and side forces): it names force ``directions`` (columns
of generalised force, n_q x k), the assembler solves ``M [a0, G] = [-bias, directions]``
once and the source's ``close(a0, G)`` returns the accelerations ``a0 + G f``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from mountopt.model.spatial.frame import Expr
from mountopt.model.spatial.inertia import Point, Spin


@dataclass
class SourceTerms:
    """A source's contribution at the current state (all CasADi expressions).

    Attributes
    ----------
    points, spins
        Its moving bodies (point masses with position Jacobians; bodies spinning about
        axes parallel to x), for ``M q'' + h`` and the kinetic energy.
    kinetic_energy
        Their exact kinetic energy (J): the model's energy function.
    forces
        Generalised forces (n_q) on every coordinate: what acts between the source and
        the powertrain (gas, friction on theta), the inputs ``u = (load torque,
        start-up moment)``, prescribed loads.
    axis_masses
        ``(mass, x)`` point masses on the crank axis that ``[powertrain]`` includes and
        the source carries as moving bodies (Table 2's reading of the counterweights).
    directions
        Columns of generalised force whose magnitudes ``close`` determines (or none).
    close
        ``(a0, G) -> accelerations`` (see the module doc); None: ``a0``.
    outputs
        ``accelerations -> {output name: expression}`` (may contain ``qdd``: the
        assembler substitutes the accelerations), in the order of ``signals``.
    signals, vectors
        :class:`~mountopt.model.signals.Signal` and ``Vector`` records of the outputs.
    drive
        Names of the outputs (driving torque N m, loss power W) whose means give the
        load that holds a speed (the periodic solvers' initial guess), or None (no
        drive: the load guess is 0).
    """

    points: list[Point]
    spins: list[Spin]
    kinetic_energy: Expr
    forces: Expr
    axis_masses: list[tuple[Expr, Expr]] = field(default_factory=list)
    directions: list[Expr] = field(default_factory=list)
    close: Callable[[Expr, Expr], Expr] | None = None
    outputs: Callable[[Expr], dict] | None = None
    signals: list = field(default_factory=list)
    vectors: list = field(default_factory=list)
    drive: tuple[str, str] | None = None
    #: ``load torque -> generalised force on the six block coordinates``: the reaction
    #: the block carries in static equilibrium (None: none).
    reaction: Callable[[Expr], list] | None = None
    #: ``(x, theta, p) -> Function free_loads(theta, theta_dot, p) -> (F, M)`` (None).
    free_loads: Callable | None = None
    cylinder_names: tuple[str, ...] = ()


@dataclass(frozen=True)
class Coordinate:
    """A generalised coordinate a receiver adds: state name, table column of the
    coordinate and of its rate, unit, typical magnitude (solver scaling), label."""

    name: str
    column: str
    rate_column: str
    unit: str
    scale: float
    label: str


@dataclass
class ReceiverTerms:
    """A receiver's contribution (all CasADi expressions of the full ``q``, ``q'``).

    Attributes
    ----------
    points
        Its point masses (positions in the engine frame with their Jacobians), for the
        inertia terms, the kinetic energy and gravity.
    potential, dissipation
        Of its own springs and dampers (J; W / 2).
    attachment
        ``mount name -> displacement (3-vector, m)`` of the receiver point the mount
        sits on (its far end); None: rigid, zero.
    outputs
        ``{mount name: force of the mount on the powertrain} -> {output: expression}``,
        in the order of ``signals``.
    signals, vectors
        Signal and Vector records of the outputs.
    """

    points: list[Point] = field(default_factory=list)
    potential: Expr = 0
    dissipation: Expr = 0
    attachment: Callable[[str], Expr] | None = None
    outputs: Callable[[dict], dict] | None = None
    signals: list = field(default_factory=list)
    vectors: list = field(default_factory=list)

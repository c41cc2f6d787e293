"""Kinds of parts and their registry: what an engine description is made of.

A mounted powertrain is a composition of parts, each of a registered kind:

* a **body**: the coordinates the mounts hold (``model.dof``): ``planar``, the
  paper's block in roll and bounce (with its own crank train: the planar model is one
  kind that fills the body and source roles), or ``spatial``, a rigid body with six
  degrees of freedom on ``[[mount]]`` tables;
* a **source**: what excites it (``[source] kind``, default ``crank-train``): the
  crank train, or prescribed ``harmonic`` loads;
* a **receiver**: what the mounts sit on (default ``ground``, rigid).

A kind is one module (:data:`mountopt.description.plugins.BUILTIN` lists the
built-in ones) that declares, in one
:class:`Kind` object, its engine-file sections (:mod:`.sections`, with units, ranges and
meanings), their validation, and what the model, solvers, metrics, design and drawing
ask of it (the methods of :class:`Body`, :class:`Source`, :class:`Receiver`). Callers
ask the kind (``composition(engine).body.modes(engine)``); nothing outside the kind
modules tests which kind an engine is. docs/architecture.md, "How to add a kind".

Kind modules are imported by name (:func:`~mountopt.description.plugins.load_builtin`)
when the first engine is read:
they are plug-ins of the description, which itself imports no model code, and they
import CasADi only inside the methods that build expressions (``import
mountopt.description.engine`` loads neither CasADi nor pandas).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from mountopt.description.plugins import load_builtin
from mountopt.description.sections import Section, register_section, unregister_section

ROLES = ("body", "source", "receiver")
_KINDS: dict[tuple[str, str], Kind] = {}


class Kind:
    """A registered kind of part. Subclasses set :attr:`role` and :attr:`name`, list
    their :attr:`sections` and override the methods their role defines.

    ``check(engine, parts)`` raises ``ValueError`` with a one-line message (naming the
    key) for what the schema of one section cannot see: values that must agree across
    sections, sections this composition requires.
    """

    role: ClassVar[str] = ""
    name: ClassVar[str] = ""
    #: One line: what the kind is (listings, docs).
    summary: ClassVar[str] = ""
    sections: ClassVar[tuple[Section, ...]] = ()

    def prepare(self, data: dict) -> dict:
        """Raw engine data before validation (defaults that depend on the kind)."""
        return data

    def check(self, engine: Any, parts: Parts) -> None:
        """Cross-section validation of a validated engine (see the class doc)."""

    def warnings(self, engine: Any) -> list[str]:
        """What the model cannot represent for this engine (one line each; shown on
        stderr by the command line, the run goes on)."""
        return []

    def speed_warnings(self, engine: Any, speeds_rpm) -> list[str]:
        """What the model holds back at these operating speeds (r/min), e.g. a pressure
        held at its nearest trace outside the traces' speeds (one line each)."""
        return []

    def __repr__(self) -> str:
        return f"<{self.role} kind {self.name!r}>"


def register_kind(kind: Kind) -> Kind:
    """Register a kind (and its sections); returns it. A kind of a role and name is
    registered once."""
    if kind.role not in ROLES:
        raise ValueError(f"kind {kind.name!r}: role {kind.role!r} not one of {ROLES}")
    key = (kind.role, kind.name)
    if key in _KINDS and type(_KINDS[key]) is not type(kind):
        raise ValueError(f"{kind.role} kind {kind.name!r} registered twice")
    for s in kind.sections:
        register_section(s)
    _KINDS[key] = kind
    return kind


def unregister_kind(role: str, name: str) -> None:
    """Remove a kind and its sections (tests that register their own)."""
    kind = _KINDS.pop((role, name), None)
    for s in getattr(kind, "sections", ()):
        unregister_section(s.name)


def kinds(role: str) -> dict[str, Kind]:
    """The registered kinds of a role, by name."""
    load_builtin()
    return {n: k for (r, n), k in _KINDS.items() if r == role}


def owner_of(section: str) -> Kind | None:
    """The kind that declares ``section`` (None for the description's own)."""
    load_builtin()
    for kind in _KINDS.values():
        if any(s.name == section for s in kind.sections):
            return kind
    return None


@dataclass(frozen=True)
class Parts:
    """The kinds an engine is composed of."""

    body: Any
    source: Any
    receiver: Any

    def __iter__(self):
        return iter((self.body, self.source, self.receiver))

    def words(self) -> str:
        """``body spatial, source crank-train, receiver ground`` (for messages)."""
        return ", ".join(f"{k.role} {k.name}" for k in self)


def _choose(role: str, name: str, where: str) -> Kind:
    known = kinds(role)
    if name not in known:
        raise ValueError(f"{where} = {name!r}: unknown {role} kind; allowed: "
                         + ", ".join(known))
    return known[name]


def select(data: dict) -> Parts:
    """The parts of raw engine data: the body from ``model.dof``, the source from
    ``[source] kind`` (default: the body's), the receiver whose section is given
    (default ``ground``). ``ValueError`` (one line) for unknown or clashing kinds."""
    model = data.get("model") if isinstance(data.get("model"), dict) else {}
    src = data.get("source") if isinstance(data.get("source"), dict) else {}
    source = None
    if "kind" in src:
        source = _choose("source", str(src["kind"]), "source.kind")
    if "dof" in model:
        body = _choose("body", str(model["dof"]), "model.dof")
    else:
        body = _choose("body", source.default_body if source is not None else "planar",
                       "model.dof")
    if source is None:
        source = _choose("source", body.default_source, "source.kind")
    given = [k for k in kinds("receiver").values() if k.selected_by(data)]
    if len(given) > 1:
        raise ValueError("receivers: " + " and ".join(f"[{k.sections[0].name}]"
                                                       for k in given)
                         + " both given; the mounts sit on one receiver")
    receiver = given[0] if given else kinds("receiver")["ground"]
    for kind in (source, receiver):
        if body.name not in kind.bodies:
            raise ValueError(
                f"{kind.role} kind {kind.name!r}: not with model.dof = {body.name!r} (it "
                "works with model.dof = " + " or ".join(repr(b) for b in kind.bodies) + ")")
    return Parts(body, source, receiver)


# -- the roles ------------------------------------------------------------------------
class Source(Kind):
    """What excites the body. ``bodies``: the body kinds it drives; ``default_body``:
    the one chosen when the engine names this source but no ``model.dof``."""

    role = "source"
    bodies: ClassVar[tuple[str, ...]] = ("spatial",)
    default_body: ClassVar[str] = "spatial"


class Receiver(Kind):
    """What the mounts sit on (``bodies``: the body kinds it carries). Selected when its
    first section is given."""

    role = "receiver"
    bodies: ClassVar[tuple[str, ...]] = ("spatial",)

    def selected_by(self, data: dict) -> bool:
        return bool(self.sections) and self.sections[0].name in data

    def coordinates(self, engine: Any) -> list:
        """The generalised coordinates it adds (:class:`mountopt.model.spatial.parts.
        Coordinate`), after the body's; none for a rigid receiver."""
        return []

    def static_load(self, engine: Any, values: dict, accel):
        """The generalised load on its coordinates of a uniform acceleration field
        ``accel`` (m/s^2, engine frame) on its masses, at parameter ``values``
        ({engine key: number}): one entry per coordinate."""
        import numpy as np

        return np.zeros(len(self.coordinates(engine)))

    def attachment_at(self, engine: Any, values: dict, q, mount: str):
        """The displacement (m, 3-vector) of the receiver point ``mount`` sits on, at
        its coordinates ``q`` (numbers): zero for a rigid receiver."""
        import numpy as np

        return np.zeros(3)


class Body(Kind):
    """The coordinates the mounts hold; ``default_source`` when the engine names none."""

    role = "body"
    default_source: ClassVar[str] = "crank-train"

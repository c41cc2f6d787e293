"""The built-in kinds of parts, imported by name when the first engine is read.

Each module of :data:`BUILTIN` registers its kinds and their sections when imported
(:func:`mountopt.description.kinds.register_kind`). The description imports them by
name, not by an import statement: they are plug-ins at the model layer (they build
expressions), the description below it (docs/architecture.md); a kind registered by
other code (a test's own, a package of kinds) needs no entry here.
"""

from __future__ import annotations

from importlib import import_module

#: The description's own sections, then the built-in kind modules, in the order their
#: sections are declared (which, with each section's ``order``, fixes the numeric keys).
BUILTIN = (
    "mountopt.description.core",
    "mountopt.model.kinds.crank_train",
    "mountopt.model.kinds.planar",
    "mountopt.model.kinds.rigid_body",
    "mountopt.model.kinds.ground",
    "mountopt.model.kinds.harmonic",
)
_LOADED = [False]


def load_builtin() -> None:
    """Import the built-in kind modules (once)."""
    if _LOADED[0]:
        return
    _LOADED[0] = True
    for module in BUILTIN:
        import_module(module)

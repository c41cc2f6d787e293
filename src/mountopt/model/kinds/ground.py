"""The rigid ground: the receiver of every engine that names no other. The mounts'
far ends do not move; it adds no coordinates, no sections and nothing to check."""

from __future__ import annotations

from mountopt.description.kinds import Receiver, register_kind


class Ground(Receiver):
    """Rigid, immovable ground (see the module doc)."""

    name = "ground"
    summary = "rigid ground: the mounts' far ends do not move"
    bodies = ("planar", "spatial")

    def selected_by(self, data: dict) -> bool:
        return False  # the default, never named

    # -- what the rigid body asks of its receiver (model/spatial/parts.py) --------------
    def spatial_terms(self, engine, P, q, qd):
        """Nothing moves: the mounts' far ends are fixed."""
        from mountopt.model.spatial.parts import ReceiverTerms

        return ReceiverTerms()

    def spatial_signals(self, engine) -> tuple[list, list]:
        return [], []


GROUND = register_kind(Ground())

"""The engine description: its sections, the kinds of parts that declare them, the
one rule of engine keys, and the files it is read from (:mod:`mountopt.description.engine` loads,
validates, overrides and exports it)."""

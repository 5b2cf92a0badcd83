"""The one base of every user-input error: :class:`InputError`.

A scenario, vehicle, georeference, wind field, mission file or command option that cannot be
used raises a subclass of it (``ScenarioError``, ``VehicleError``, ``GeoError``,
``WindError``, ``MissionFormatError``, ...) with a one-line message naming the key and the
value; the command prints that line and exits 2 (docs/architecture.md, "Bad input"). Any
other exception is a bug of ours, never bad input: the command shows its traceback and exits
1. (The command's own option and output errors, ``swarm.cli.UsageError`` and
``swarm.runtime.fileio.OutputError``, stay plain ValueErrors so that ``fireswarm --help`` imports no
numerical code; ``swarm.cli`` lists them with this class.) ``InputError`` is a
``ValueError``, so callers that catch ``ValueError`` keep working.
"""

from __future__ import annotations

__all__ = ["InputError"]


class InputError(ValueError):
    """Input that cannot be used; the message names the key/field and the value."""

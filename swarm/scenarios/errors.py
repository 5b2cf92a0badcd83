"""The error of a scenario that cannot be used: below the loader (:mod:`swarm.scenarios.scenario`)
and its georeference (:mod:`swarm.scenarios.georef`), which both raise it."""

from __future__ import annotations

from trajopt.base.errors import InputError

__all__ = ["ScenarioError"]


class ScenarioError(InputError):
    """A scenario that cannot be used; the message names the key and the value."""

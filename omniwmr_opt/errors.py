"""Typed errors that carry what a user needs to fix the input.

Every error the CLI reports on bad input is an :class:`OmniWMRError`; the CLI prints ``str(err)`` on one
line and exits with ``err.exit_code`` (2 for bad input, 3 for an infeasible plan).
"""

from __future__ import annotations

from pathlib import Path


class OmniWMRError(Exception):
    """Base class of the toolkit's user-facing errors."""

    exit_code = 2


class ModelError(OmniWMRError):
    """A robot model (YAML or overrides) is malformed or physically inconsistent."""


class ProblemError(OmniWMRError):
    """A problem file or trajectory file is malformed."""


class ReachError(OmniWMRError):
    """A torch target lies outside the arm's workspace.

    Attributes
    ----------
    index : int or None
        Index of the offending target (sample along the seam), if known.
    distance : float
        How far outside the reachable annulus the wrist centre is (m, > 0).
    """

    def __init__(self, message: str, index: int | None = None, distance: float = float("nan")):
        super().__init__(message)
        self.index = index
        self.distance = distance


class ConfigError(OmniWMRError):
    """An environment setting is malformed (e.g. ``OMNIWMR_OPT_CACHE_SIZE``)."""


class InfeasibleError(OmniWMRError):
    """The optimizer found no plan satisfying the limits; the message names the binding constraint."""

    exit_code = 3


def format_validation_error(exc, source: str | Path | None, relocate=None) -> str:
    """One line per pydantic error: ``source: field.path: message (got value)``; ``relocate(loc) -> loc``
    rewrites each error's location (a tuple of keys and indices) first, e.g. to drop a union's tag."""
    where = f"{source}: " if source is not None else ""
    lines = []
    for err in exc.errors():
        loc = tuple(err.get("loc", ()))
        loc = ".".join(str(p) for p in (relocate(loc) if relocate else loc)) or "<top level>"
        msg = err.get("msg", "invalid")
        if err.get("type") in ("extra_forbidden", "unexpected_keyword_argument"):
            msg = "unknown key (check its spelling)"
        got = err.get("input")
        got_txt = "" if err.get("type") in ("missing", "extra_forbidden", "unexpected_keyword_argument") else f" (got {got!r})"
        if len(got_txt) > 80:
            got_txt = got_txt[:77] + "...)"
        lines.append(f"{where}{loc}: {msg}{got_txt}")
    return "; ".join(lines)

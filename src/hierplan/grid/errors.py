"""Errors of :mod:`hierplan.grid`."""

from __future__ import annotations

from hierplan.errors import HierplanError

__all__ = ["GridError", "GridQueryError", "MapFormatError", "ScenarioFormatError"]


class GridError(HierplanError):
    """Base class of every error raised by the grid planners."""


class MapFormatError(GridError):
    """A Moving AI ``.map`` file is malformed; the message names the file and line number."""


class ScenarioFormatError(GridError):
    """A Moving AI ``.scen`` file is malformed; the message names the file and line number."""


class GridQueryError(GridError):
    """A search request is invalid: a cell outside the grid, a blocked start, a bad option."""

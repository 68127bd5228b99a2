"""Errors of :mod:`hierplan.runtime` (process management, the node graph, the demo)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from hierplan.errors import HierplanError

__all__ = ["ExecutableMissingError", "GraphError", "HierplanRuntimeError", "ProcessManagerError"]


class HierplanRuntimeError(HierplanError):
    """Base of the run-time errors."""


class ProcessManagerError(HierplanRuntimeError):
    """A node process could not be started or managed."""


class ExecutableMissingError(ProcessManagerError):
    """One or more colcon-installed node executables do not exist (the workspace is not built).

    ``specs`` are the :class:`hierplan.runtime.procman.NodeSpec` objects that are missing.
    """

    def __init__(self, specs: Sequence[Any]) -> None:
        self.specs = list(specs)
        names = ", ".join(f"{s.package}/{s.executable} (node {s.name!r})" for s in self.specs)
        super().__init__(
            f"node executable(s) not built: {names}; run 'make setup' to build the workspace "
            "(colcon build of the hierplan_* packages)"
        )


class GraphError(HierplanRuntimeError):
    """The node graph cannot be described for the request (bad world, bad time scale)."""

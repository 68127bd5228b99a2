"""hierplan: the ROS-free core of a hierarchical motion planner.

Subpackages, one per capability, each with its own ``errors`` module:

- :mod:`hierplan.geometry` -- convex polygons and their half-plane form;
- :mod:`hierplan.world` -- the YAML world file, its loader and validator.

All quantities are SI (metres, seconds, radians) in the ``map`` frame (REP 103/105).
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]

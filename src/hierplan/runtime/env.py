"""The environment a hierplan process needs, computed from the checkout (no sourcing needed).

``scripts/setup.sh`` puts a ``hierplan-workspace.pth`` into ``.venv`` that calls
:func:`apply_workspace_env` at every interpreter start, before the ROS wheels' bootstrapper
re-executes Python with the final ``LD_LIBRARY_PATH``. So every venv Python -- ``./hierplan``,
pytest, and the colcon-installed node executables under ``install/<pkg>/lib/<pkg>/`` -- finds
the generated messages and keeps DDS discovery on this machine. This module must stay cheap to
import: it runs at every start.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping
from pathlib import Path

__all__ = ["ROS_PACKAGES", "apply_workspace_env", "workspace_env", "workspace_root"]

#: The workspace's colcon packages.
ROS_PACKAGES = (
    "hierplan_msgs",
    "hierplan_global",
    "hierplan_mid",
    "hierplan_vision",
    "hierplan_terk_bridge",
)

_PY = f"python{sys.version_info.major}.{sys.version_info.minor}"

#: Defaults applied only when the user has not set the variable.
DEFAULTS = {
    "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
    "RCUTILS_COLORIZED_OUTPUT": "0",
}


def workspace_root() -> Path:
    """The checkout's root directory (where ``install/`` and ``.venv/`` live)."""
    override = os.environ.get("HIERPLAN_ROOT")
    if override:
        return Path(override)
    return Path(__file__).resolve().parents[3]


def _prepend(value: str | None, items: list[str]) -> str:
    parts = [p for p in (value or "").split(os.pathsep) if p]
    new = [i for i in items if i not in parts]
    return os.pathsep.join(new + parts)


def _egg_link_targets(sites: list[str]) -> list[str]:
    out: list[str] = []
    for site in sites:
        try:
            links = [e for e in os.scandir(site) if e.name.endswith(".egg-link")]
        except OSError:
            continue
        for link in links:
            try:
                with open(link.path) as f:
                    target = f.readline().strip()
            except OSError:
                continue
            if target and target not in out:
                out.append(target)
    return out


def workspace_env(
    base: Mapping[str, str] | None = None, root: Path | None = None
) -> dict[str, str]:
    """Return a copy of ``base`` (default ``os.environ``) extended for the built workspace.

    Adds each package's install prefix to ``AMENT_PREFIX_PATH``, its ``lib`` to
    ``LD_LIBRARY_PATH`` and its site-packages to ``PYTHONPATH``, and applies
    :data:`DEFAULTS` where unset (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` among them).
    """
    env = dict(os.environ if base is None else base)
    root = root or workspace_root()
    install = root / "install"
    prefixes = [str(install / p) for p in ROS_PACKAGES if (install / p).is_dir()]
    venv = root / ".venv"
    env["AMENT_PREFIX_PATH"] = _prepend(env.get("AMENT_PREFIX_PATH"), [*prefixes, str(venv)])
    env["LD_LIBRARY_PATH"] = _prepend(env.get("LD_LIBRARY_PATH"), [f"{p}/lib" for p in prefixes])
    sites = [f"{p}/lib/{_PY}/site-packages" for p in prefixes]
    # --symlink-install leaves an egg-link whose target (build/<pkg>, with the .egg-info the
    # console scripts look up) is only found via a .pth, which PYTHONPATH entries never read.
    sites += _egg_link_targets(sites)
    env["PYTHONPATH"] = _prepend(env.get("PYTHONPATH"), [*sites, str(root / "src")])
    for key, value in DEFAULTS.items():
        env.setdefault(key, value)
    env["HIERPLAN_ROOT"] = str(root)
    return env


def apply_workspace_env() -> None:
    """Apply :func:`workspace_env` to this process (environment and ``sys.path``)."""
    env = workspace_env()
    for key in ("AMENT_PREFIX_PATH", "LD_LIBRARY_PATH", "PYTHONPATH", "HIERPLAN_ROOT", *DEFAULTS):
        os.environ[key] = env[key]
    for site in env["PYTHONPATH"].split(os.pathsep):
        if site and site not in sys.path:
            sys.path.append(site)

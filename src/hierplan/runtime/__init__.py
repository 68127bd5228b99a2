"""Run-time plumbing that is not an algorithm: the workspace environment, process management."""

from __future__ import annotations

from hierplan.runtime.env import (
    ROS_PACKAGES,
    apply_workspace_env,
    workspace_env,
    workspace_root,
)

__all__ = ["ROS_PACKAGES", "apply_workspace_env", "workspace_env", "workspace_root"]

"""Write requirements.lock from the current .venv: every pip-installed distribution, pinned.

The ros-jazzy wheels carry egg-info metadata of the ROS packages they bundle (action_msgs, ...);
those are not PyPI projects and are left out. Run: .venv/bin/python scripts/lock.py
"""

from __future__ import annotations

import importlib.metadata as md
from pathlib import Path

SKIP = {"hierplan", "pip"}
HEADER = """\
# Exact pins of everything scripts/setup.sh installs into .venv (Python 3.11).
# Top-level needs: the ros-jazzy rclpy/common-interfaces wheels and their rosidl build extras,
# colcon, numpy, scipy, casadi, opencv-python-headless, shapely, pyyaml, rosbags, zeroc-ice,
# matplotlib, networkx (benchmark baseline), pytest, hypothesis, ruff, mypy.
# Regenerate with: .venv/bin/python scripts/lock.py
"""


def main() -> None:
    pins: dict[str, str] = {}
    for dist in md.distributions():
        if dist.read_text("INSTALLER") is None:  # egg-info bundled inside a ros wheel
            continue
        name = dist.metadata["Name"]
        if name.lower() in SKIP:
            continue
        pins[name.lower()] = f"{name}=={dist.version}"
    out = Path(__file__).resolve().parent.parent / "requirements.lock"
    out.write_text(HEADER + "\n".join(pins[k] for k in sorted(pins)) + "\n")
    print(f"wrote {len(pins)} pins to {out}")


if __name__ == "__main__":
    main()

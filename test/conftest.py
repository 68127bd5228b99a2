"""Session-wide test setup: local-only DDS discovery and a ROS domain id of this run's own.

``ROS_AUTOMATIC_DISCOVERY_RANGE`` defaults to LOCALHOST. ``ROS_DOMAIN_ID`` is taken from the
environment when the user set it; otherwise the session claims a free id in 1..100 with an
exclusive lock file, so two test runs on one machine never see each other's nodes.
"""

from __future__ import annotations

import fcntl
import os
import random
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import pytest
from hypothesis import HealthCheck, settings

# Timings are not behaviour: no Hypothesis deadlines (machines and CI load differ). CI runs
# derandomised so a red build reproduces; locally every run explores new examples.
settings.register_profile(
    "dev", deadline=None, suppress_health_check=[HealthCheck.too_slow], print_blob=True
)
settings.register_profile(
    "ci",
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
    print_blob=True,
)
settings.load_profile("ci" if os.environ.get("CI") else os.environ.get("HYPOTHESIS_PROFILE", "dev"))

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")

_DOMAIN_LOCK: IO[str] | None = None


def _claim_domain_id() -> int:
    global _DOMAIN_LOCK
    ids = list(range(1, 101))
    random.shuffle(ids)
    lock_dir = Path(os.environ.get("TMPDIR", "/tmp"))
    for i in ids:
        f = (lock_dir / f"hierplan-ros-domain-{i}.lock").open("w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _DOMAIN_LOCK = f  # held until the interpreter exits
        return i
    raise RuntimeError("no free ROS_DOMAIN_ID in 1..100")


if "ROS_DOMAIN_ID" not in os.environ:
    os.environ["ROS_DOMAIN_ID"] = str(_claim_domain_id())

REPO = Path(__file__).resolve().parent.parent


@pytest.hookimpl(tryfirst=True, hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Iterator[None]:
    """Record each phase's report on the item, so fixtures can tell whether the test failed."""
    outcome = yield
    rep = outcome.get_result()
    setattr(item, f"rep_{rep.when}", rep)


def pytest_report_header(config: pytest.Config) -> list[str]:
    return [
        f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}"
    ]

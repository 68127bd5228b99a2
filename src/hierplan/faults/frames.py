"""A faulty camera's frame stream: seeded frame loss, a fixed delay and a frozen image."""

from __future__ import annotations

import collections
import math
from typing import Generic, TypeVar

import numpy as np

from hierplan.faults.errors import FaultError

__all__ = ["FREEZE_MODES", "MAX_DELAY", "FrameFaults"]

S = TypeVar("S")
P = TypeVar("P")

#: ``freeze`` settings: "" (off), "repeat" (the image frozen at the moment the freeze began is
#: published again with every new stamp, as a stuck sensor buffer would be), "silent" (no
#: frames at all).
FREEZE_MODES = ("", "repeat", "silent")

#: Longest frame delay, s (bounds the queue: at 240 Hz at most 480 frames wait).
MAX_DELAY = 2.0


class FrameFaults(Generic[S, P]):
    """Decides which rendered frames a camera publishes, and when.

    The camera offers each rendered frame (its stamp and payload) with :meth:`offer` and
    publishes what :meth:`due` returns. A frame is dropped with probability ``drop_rate``
    (decided at offer time from a generator seeded with ``seed``, so a run is reproducible);
    the others wait ``delay`` s (camera clock) and keep their render stamp, so they arrive
    stale. ``freeze`` (see :data:`FREEZE_MODES`) replaces every frame offered while it is on.
    All settings may change between frames (:meth:`configure`); without faults every frame is
    due at once, unchanged.
    """

    def __init__(
        self, drop_rate: float = 0.0, delay: float = 0.0, freeze: str = "", seed: int = 0
    ) -> None:
        self._rng = np.random.default_rng(seed)
        self._queue: collections.deque[tuple[float, S, P]] = collections.deque()
        self._last: P | None = None
        self._frozen: P | None = None
        self.drop_rate = 0.0
        self.delay = 0.0
        self.freeze = ""
        self.dropped = 0
        self.configure(drop_rate, delay, freeze)

    @staticmethod
    def problem(drop_rate: float, delay: float, freeze: str) -> str:
        """Why these settings are invalid ("" when valid): ``drop_rate`` in [0, 1), ``delay``
        in [0, :data:`MAX_DELAY`] s, ``freeze`` one of :data:`FREEZE_MODES`."""
        if not (math.isfinite(drop_rate) and 0.0 <= drop_rate < 1.0):
            return f"drop_rate must be in [0, 1), got {drop_rate}"
        if not (math.isfinite(delay) and 0.0 <= delay <= MAX_DELAY):
            return f"delay must be in [0, {MAX_DELAY}] s, got {delay}"
        if freeze not in FREEZE_MODES:
            return f"freeze must be one of {FREEZE_MODES}, got {freeze!r}"
        return ""

    def configure(self, drop_rate: float, delay: float, freeze: str) -> None:
        """Change the settings from the next frame on. Raises :class:`FaultError` for invalid
        settings (see :meth:`problem`), leaving the old ones."""
        why = self.problem(drop_rate, delay, freeze)
        if why:
            raise FaultError(why)
        if freeze and not self.freeze:
            self._frozen = self._last  # the image the camera shows when it freezes
        if not freeze:
            self._frozen = None
        self.drop_rate, self.delay, self.freeze = float(drop_rate), float(delay), freeze

    def offer(self, now: float, stamp: S, payload: P) -> None:
        """A frame rendered at ``now`` (s, camera clock) with ``stamp`` and ``payload``."""
        if self.freeze == "silent":
            return
        if self.freeze == "repeat":
            payload = self._frozen if self._frozen is not None else payload
            self._frozen = payload
        else:
            self._last = payload
        if self.drop_rate > 0.0 and self._rng.random() < self.drop_rate:
            self.dropped += 1
            return
        self._queue.append((now + self.delay, stamp, payload))

    def due(self, now: float) -> list[tuple[S, P]]:
        """The frames to publish at ``now`` (s), oldest first: those whose delay has passed."""
        out: list[tuple[S, P]] = []
        while self._queue and self._queue[0][0] <= now:
            _, stamp, payload = self._queue.popleft()
            out.append((stamp, payload))
        return out

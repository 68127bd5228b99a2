"""One source per plan: the rule that keeps a stray publisher from replacing a node's input."""

from __future__ import annotations

__all__ = ["single_source_problem"]


def single_source_problem(topic: str, publishers: int, source: str) -> str:
    """Why a message on ``topic`` is refused while ``publishers`` publishers are matched on it
    ("" when at most one is): its content comes from one ``source`` (e.g. "global planner"),
    and with two a stranger's messages cannot be told from the real one's."""
    if publishers <= 1:
        return ""
    return f"{publishers} publishers on {topic}, one {source} allowed"

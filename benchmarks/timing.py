"""Timing and result rows shared by the benchmarks.

Every problem times formation and each alternative in the same process, interleaved (A, B, C,
A, B, C, ...) so that a load on the machine falls on all of them alike, and keeps the best of
the repetitions. A row also carries the accuracy of its result against a tight reference.
"""

from __future__ import annotations

import time


def interleaved(candidates: dict, repeat: int) -> dict:
    """Best wall time (s) of each ``name -> callable`` over ``repeat`` interleaved rounds.

    Returns ``name -> (seconds, last result)``; every callable runs once before timing.
    """
    results = {name: fn() for name, fn in candidates.items()}  # warm: caches, first builds
    best = dict.fromkeys(candidates, float("inf"))
    for _ in range(repeat):
        for name, fn in candidates.items():
            start = time.perf_counter()
            results[name] = fn()
            best[name] = min(best[name], time.perf_counter() - start)
    return {name: (best[name], results[name]) for name in candidates}


def row(name: str, role: str, seconds: float, accuracy: dict, note: str = "") -> dict:
    """One result row: ``role`` is "formation", "strongest" (the alternative the target is
    against), "alternative" or "former baseline"."""
    return dict(name=name, role=role, seconds=seconds, accuracy=accuracy, note=note)


def with_ratios(rows: list[dict]) -> list[dict]:
    """Each row's ``ratio``: its time over formation's (> 1: formation is faster)."""
    ours = next(r["seconds"] for r in rows if r["role"] == "formation")
    return [dict(r, ratio=r["seconds"] / ours) for r in rows]

"""Shared timing helper of the bench/ scripts (imported as a sibling module)."""
from __future__ import annotations

import time
from typing import Callable


def best_us(fn: Callable[[], object], n: int, repeats: int = 3) -> float:
    """Best of ``repeats`` runs of ``fn`` (which does ``n`` samples), in us per sample."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return 1e6 * best / n

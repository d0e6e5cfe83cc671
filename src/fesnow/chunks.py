"""The fixed split of a loop into chunks, which depends on the item count only, never on the thread
count: each chunk writes its own rows and one row of per-chunk sums, reduced in a fixed order, so that
results are bitwise the same for any number of threads (docs/architecture.md)."""
from __future__ import annotations

from numba import njit


def n_chunks(n: int) -> int:
    """Number of chunks of a loop over n items."""
    return max(1, min(256, n))


@njit(cache=True, inline="always")
def chunk_range(c, n, nch):
    """Items [lo, hi) of chunk c of nch over n items."""
    return c * n // nch, (c + 1) * n // nch

"""CPU runtime settings that matter for HMM workloads: intra-op threads and denormals.

HMM recursions run one small tensor operation per frame. On CPU, torch's intra-op thread pool
only adds synchronisation to such operations, and when the cores are shared with other
processes each operation can stall for milliseconds (measured: 0.6 s vs 7 s for the same fit
on 2 busy cores). `num_threads` runs a block with a given thread count and restores the
previous one. float32 arithmetic on CPU also slows 25-100x on denormal numbers;
`flush_denormals` switches on flush-to-zero (there is no getter, so it stays on).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch

__all__ = ["flush_denormals", "num_threads"]


@contextmanager
def num_threads(n: int | None) -> Iterator[None]:
    """Run the block with ``torch.set_num_threads(n)``; ``None`` leaves the setting alone."""
    if n is None:
        yield
        return
    if int(n) < 1:
        raise ValueError(f"n_threads must be >= 1 or None, got {n}")
    old = torch.get_num_threads()
    if old == int(n):
        yield
        return
    torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(old)


def flush_denormals() -> bool:
    """Switch on flush-to-zero for denormal floats (SSE3 CPUs); return whether it took."""
    return bool(torch.set_flush_denormal(True))

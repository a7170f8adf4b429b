"""Run seeds derived from a file's seed: reproducible, independent streams per run."""

from __future__ import annotations

import numpy as np


def derive_seed(root: int, replicate: int, point: int | None = None) -> int:
    """The run seed (0 ≤ seed < 2⁶³) of replicate ``replicate`` (of ``point``, if given),
    derived from the file's seed ``root`` with :class:`numpy.random.SeedSequence`."""
    key = (replicate,) if point is None else (point, replicate)
    state = np.random.SeedSequence(entropy=root, spawn_key=key).generate_state(1, np.uint64)
    return int(state[0] >> np.uint64(1))


def run_seeds(seeds: int | list[int], root: int, point: int | None = None) -> list[int]:
    """The run seeds of a point: ``seeds`` itself when a list, else ``seeds`` seeds derived
    from ``root`` (for ``point`` when given, else the same for every point)."""
    if isinstance(seeds, list):
        return [int(s) for s in seeds]
    return [derive_seed(root, k, point) for k in range(seeds)]

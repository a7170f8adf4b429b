"""Counter-based random numbers for the compiled step: one value per (key, step, robot, other).

Sensing noise and message loss are drawn inside the fused step, for every robot and every
neighbour at every step. A stream generator (numpy's Generator) would tie the values to the
order they are drawn in, and so to the split of the work between threads and calls. Here each
value is a pure function of its coordinates instead: the 64-bit ``key`` (drawn once from the
run's seeded generator), the step index, the two robots' rows and a stream number, mixed by
SplitMix64 (Steele, Lea & Flood, "Fast splittable pseudorandom number generators", OOPSLA
2014). So the same seed gives the same noise whatever the thread count, and a run resumed from
a checkpoint (which holds the step) continues the same sequence bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from swarmfield._jit import scalar

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_TWO53 = 1.0 / 9007199254740992.0  # 2^-53
TWO_PI = 2.0 * math.pi


@scalar
def mix64(z):
    """SplitMix64's finaliser: a bijective scramble of a uint64."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@scalar
def counter_bits(key, step, i, j, stream):
    """64 random bits for the coordinates (key, step, i, j, stream) (all non-negative)."""
    z = mix64(np.uint64(key) + _GOLDEN * np.uint64(stream + 1))
    z = mix64(z ^ (np.uint64(step) * _GOLDEN))
    z = mix64(z ^ (np.uint64(i) * _M1))
    return mix64(z ^ (np.uint64(j) * _M2 + _GOLDEN))


@scalar
def counter_uniform(key, step, i, j, stream):
    """A uniform double in [0, 1) for the coordinates (53 random bits)."""
    return float(counter_bits(key, step, i, j, stream) >> _S11) * _TWO53


@scalar
def counter_normal(key, step, i, j, stream):
    """A standard normal for the coordinates (Box–Muller on two uniforms of the stream)."""
    u1 = counter_uniform(key, step, i, j, 2 * stream)
    u2 = counter_uniform(key, step, i, j, 2 * stream + 1)
    return math.sqrt(-2.0 * math.log(1.0 - u1)) * math.cos(TWO_PI * u2)

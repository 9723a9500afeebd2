"""A counter-based random number generator: every draw is a pure function of its coordinates.

``uniforms(seed, tick, round, sender, receiver, stream, count)`` hashes the coordinates with
SplitMix64 (a bijective 64-bit mixer), so the same link, tick and round get the same numbers in any
process, in any order, at any time: impairment decisions repeat exactly whatever the timing.
Scalar draws use Python integers (a few microseconds each); long noise vectors use numpy.
"""

from __future__ import annotations

import numpy as np

MASK = 0xFFFFFFFFFFFFFFFF
GOLDEN = 0x9E3779B97F4A7C15
_TWO_53 = float(2**53)


def mix(x: int) -> int:
    """SplitMix64's finaliser of x + golden ratio (a bijection of 64-bit integers)."""
    x = (x + GOLDEN) & MASK
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & MASK
    return x ^ (x >> 31)


def key(*coordinates: int) -> int:
    state = 0
    for value in coordinates:
        state = mix(state ^ (int(value) & MASK))
    return state


def uniforms(seed: int, tick: int, round_index: int, sender: int, receiver: int, stream: int, count: int = 1) -> list[float]:
    """``count`` floats uniform in [0, 1) for these coordinates."""
    base = key(seed, tick, round_index, sender, receiver, stream)
    return [(mix((base + k * GOLDEN) & MASK) >> 11) / _TWO_53 for k in range(count)]


def _mix_array(x: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore"):
        x = x + np.uint64(GOLDEN)
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return x ^ (x >> np.uint64(31))


def normals(seed: int, tick: int, round_index: int, sender: int, receiver: int, stream: int, count: int) -> np.ndarray:
    """``count`` standard normal floats (Box-Muller on counter-based uniforms), as an array."""
    pairs = (count + 1) // 2
    base = np.uint64(key(seed, tick, round_index, sender, receiver, stream))
    with np.errstate(over="ignore"):
        bits = _mix_array(base + np.arange(2 * pairs, dtype=np.uint64) * np.uint64(GOLDEN))
    u = (bits >> np.uint64(11)).astype(np.float64) / _TWO_53
    radius = np.sqrt(-2.0 * np.log1p(-u[:pairs]))  # 1 - u lies in (0, 1]
    angle = 2.0 * np.pi * u[pairs:]
    return np.concatenate([radius * np.cos(angle), radius * np.sin(angle)])[:count]

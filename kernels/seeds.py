"""Seeds of the random kernels: one salt per kernel, mixed into the caller's seed.

Salts keep the random streams of different kernels apart when callers reuse one seed:
wp.rand_init(seed, tid) with the same (seed, tid) in two kernels would give the same numbers.
All salts live here so that they stay distinct. No Warp import.
"""

from __future__ import annotations

SALT_LABELS = 1  # primitives.draw_labels
SALT_ENV_RESET = 11  # env.reset_done: reset noise and goal draws


def stream_seed(seed: int, salt: int) -> int:
    """Mix a user seed (any Python int) and a per-kernel salt into a non-negative int32 (splitmix64)."""
    z = (int(seed) * 0x9E3779B97F4A7C15 + (salt + 1) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
    z ^= z >> 31
    return int(z & 0x7FFFFFFF)

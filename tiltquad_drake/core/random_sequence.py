"""Reproducible piecewise-constant noise: sample k is a pure function of (seed, stream, k).

Used by the Gaussian wind and the sensor-noise block. Sample k is entry k mod 4096 of block
k // 4096 of standard normals drawn by ``default_rng(SeedSequence([seed, stream, block]))``, so
a reset context, a second system with the same seed, or a run that starts late all see the
same bits, and two blocks with the same seed but different streams are independent.
"""

import numpy as np

from tiltquad_drake.core.errors import ConfigError

BLOCK = 4096  # samples per pre-drawn block


class NormalSequence:
    """Standard-normal vectors of ``width`` entries indexed by k ≥ 0."""

    def __init__(self, seed: int, width: int, stream: int = 0) -> None:
        self._key = [int(seed), int(stream)] if stream else [int(seed)]
        self._width = int(width)
        self._blocks: dict[int, np.ndarray] = {}

    def _block(self, b: int) -> np.ndarray:
        block = self._blocks.get(b)
        if block is None:
            rng = np.random.default_rng(np.random.SeedSequence([*self._key, b]))
            block = rng.standard_normal((BLOCK, self._width))
            block.flags.writeable = False
            self._blocks[b] = block
        return block

    def __getitem__(self, k: int) -> np.ndarray:
        k = int(k)
        if k < 0:
            raise ConfigError(f"sample index must be >= 0, got {k}")
        return self._block(k // BLOCK)[k % BLOCK]

    def take(self, indices: np.ndarray) -> np.ndarray:
        """Samples at an array of indices, shape (len, width)."""
        k = np.asarray(indices, dtype=np.int64)
        out = np.empty((k.size, self._width))
        blocks = k // BLOCK
        for b in np.unique(blocks):
            sel = blocks == b
            out[sel] = self._block(int(b))[k[sel] % BLOCK]
        return out

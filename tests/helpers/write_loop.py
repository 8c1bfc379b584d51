"""Test helper: write a valid tilt log.npz over and over until killed.

python write_loop.py OUT.npz SAMPLES atomic|plain

Before each write it prints ``writing K`` and after it ``wrote K`` (flushed), so a test can
send SIGKILL while a write is in progress. ``plain`` writes with ``np.savez`` straight to the
path (the non-atomic control), ``atomic`` through :func:`tiltquad_drake.core.io.write_npz_atomic`.
Log K has every signal filled with K, so a reader can tell which complete write it sees.
"""

import sys

import numpy as np

from tiltquad_drake.core.io import write_npz_atomic
from tiltquad_drake.core.log_format import pack_meta
from tiltquad_drake.tilt.contract import LOG_SIGNALS as TILT_SIGNALS


def main() -> None:
    path, samples, mode = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    k = 0
    while True:
        log = {"time": np.arange(samples) * 0.025, "meta": pack_meta({"kind": "tilt", "k": k})}
        for key, width in TILT_SIGNALS.items():
            log[key] = np.full((samples, width), float(k))
        print(f"writing {k}", flush=True)
        if mode == "atomic":
            write_npz_atomic(path, log)
        else:
            np.savez(path, **log)
        print(f"wrote {k}", flush=True)
        k += 1


if __name__ == "__main__":
    main()

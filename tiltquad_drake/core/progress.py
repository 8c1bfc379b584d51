"""Progress bars of the command line (tqdm on stderr), for simulated time and for run counts."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

from tiltquad_drake.core.vehicle import Progress


@contextlib.contextmanager
def simulated_time_bar(duration_s: float, name: str, *, enabled: bool) -> Iterator[Progress | None]:
    """A bar over ``duration_s`` simulated seconds; yields the run's ``progress`` callback
    (None when disabled). The bar is removed when the run ends."""
    if not enabled:
        yield None
        return
    from tqdm import tqdm

    bar = tqdm(total=round(duration_s, 3), unit="sim s", desc=name, leave=False)

    def progress(t: float) -> None:
        bar.n = round(min(t, duration_s), 3)
        bar.refresh()

    try:
        yield progress
    finally:
        bar.close()


class RunCountBar:
    """A bar over a campaign's runs with a count of failed ones; call it as runs finish."""

    def __init__(self, name: str, *, enabled: bool) -> None:
        self._name, self._enabled = name, enabled
        self._bar: Any = None
        self._failed = 0

    def __call__(self, done: int, total: int, record: dict[str, Any] | None) -> None:
        if not self._enabled:
            return
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=done, unit="run", desc=self._name)
            return
        self._failed += record is not None and record["status"] != "ok"
        self._bar.set_postfix(failed=self._failed, refresh=False)
        self._bar.update(done - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

"""Atomic writes and the validating log loader."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.io import atomic_open, write_json_atomic, write_npz_atomic
from tiltquad_drake.core.log_format import load_log, pack_meta
from tiltquad_drake.tilt.contract import LOG_SIGNALS as TILT_SIGNALS


def _tilt_log(n: int = 5) -> dict[str, np.ndarray]:
    log = {"time": np.arange(n) * 0.025, "meta": pack_meta({"kind": "tilt", "name": "t"})}
    for key, width in TILT_SIGNALS.items():
        log[key] = np.zeros((n, width))
    return log


def test_atomic_open_keeps_previous_file_on_error(tmp_path):
    path = tmp_path / "a.json"
    write_json_atomic(path, {"x": 1})
    with pytest.raises(RuntimeError), atomic_open(path, "w") as handle:
        handle.write('{"x": 2, "trunc')
        raise RuntimeError("killed mid-write")
    assert json.loads(path.read_text()) == {"x": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]  # no temporary left behind


def test_json_writes_non_finite_as_null(tmp_path):
    write_json_atomic(tmp_path / "m.json", {"a": float("nan"), "b": np.float64(2.0)})
    assert json.loads((tmp_path / "m.json").read_text()) == {"a": None, "b": 2.0}


def test_npz_is_bitwise_reproducible(tmp_path):
    log = _tilt_log()
    write_npz_atomic(tmp_path / "a.npz", log)
    write_npz_atomic(tmp_path / "b.npz", dict(reversed(list(log.items()))))
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()
    # Zip entries carry a timestamp (np.savez of older NumPy stamps the wall clock): fixed here.
    with zipfile.ZipFile(tmp_path / "a.npz") as zf:
        assert {info.date_time for info in zf.infolist()} == {(1980, 1, 1, 0, 0, 0)}
    with np.load(tmp_path / "a.npz") as back:
        assert sorted(back.files) == sorted(log)
        np.testing.assert_array_equal(back["state"], log["state"])


def test_load_log_round_trip(tmp_path):
    write_npz_atomic(tmp_path / "log.npz", _tilt_log())
    data, meta = load_log(tmp_path / "log.npz")
    assert meta["kind"] == "tilt" and data["state"].shape == (5, 13)


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda log: log.pop("meta"), "needs 'time' and 'meta'"),
        (lambda log: log.update(meta=pack_meta({"kind": "other"})), "meta.kind"),
        (lambda log: log.pop("tilt_angles"), "missing signal 'tilt_angles'"),
        (lambda log: log.update(state=np.zeros((5, 12))), "signal 'state' must have shape"),
        (lambda log: log.update(time=np.zeros(5)), "increasing"),
    ],
)
def test_load_log_rejects_foreign_files(tmp_path, mutate, message):
    log = _tilt_log()
    mutate(log)
    write_npz_atomic(tmp_path / "log.npz", log)
    with pytest.raises(ConfigError, match=message):
        load_log(tmp_path / "log.npz")


def test_load_log_rejects_missing_and_truncated(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_log(tmp_path / "nope.npz")
    write_npz_atomic(tmp_path / "log.npz", _tilt_log())
    data = (tmp_path / "log.npz").read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(ConfigError, match="not a readable .npz"):
        load_log(tmp_path / "cut.npz")
    (tmp_path / "text.npz").write_text("hello")
    with pytest.raises(ConfigError, match="not a readable .npz"):
        load_log(tmp_path / "text.npz")

"""Replay a saved log in a live Meshcat, or export its replay.html again.

No re-simulation: the log (validated by :func:`tiltquad_drake.core.log_format.load_log`) holds every
pose, tilt angle and flag. Tilting-quadrotor logs draw the room scene, illumination logs
(``meta["kind"] == "illumination"``) the road scene of :mod:`.illumination_scene`.
``scripts/replay.py`` is the command-line front end of :func:`main`.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np
from pydrake.geometry import Meshcat

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.log_format import load_log
from tiltquad_drake.illumination.scene.animation import (
    check_signals,
    publish_illumination_run,
    scene_settings,
)
from tiltquad_drake.illumination.scene.parts import parts_for_log
from tiltquad_drake.tilt.room import DEFAULT_ROOM, Room
from tiltquad_drake.tilt.scene.animation import (
    RecordingSummary,
    drone_look_from_meta,
    find_collision,
    publish_run,
)
from tiltquad_drake.tilt.scene.layout import TiltQuadScene
from tiltquad_drake.viz.drone_model import body_pose
from tiltquad_drake.viz.recording import frame_schedule, make_meshcat


def load_tilt_log(path: str | os.PathLike[str]) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """:func:`load_log`, refusing logs of other kinds (the viewer draws the tilting quadrotor)."""
    signals, meta = load_log(path)
    if meta.get("kind") != "tilt":
        raise ConfigError(f"log file {os.fspath(path)!r} is a {meta.get('kind')!r} log, not 'tilt'")
    return signals, meta


def load_replay_log(path: str | os.PathLike[str]) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """:func:`load_log` for either kind; an illumination log must hold its scene's signals."""
    signals, meta = load_log(path)
    if meta.get("kind") == "illumination":
        try:
            check_signals(signals)
        except ConfigError as exc:
            raise ConfigError(
                f"log file {os.fspath(path)!r} is an 'illumination' log (not 'tilt') that cannot "
                f"be replayed: {exc}"
            ) from None
    return signals, meta


def paced_samples(
    time_s: np.ndarray,
    speed: float,
    fps: float,
    clock: Callable[[], float],
    sleep: Callable[[float], None],
) -> Iterator[int]:
    """Log sample indices to show now, at ``speed`` × real time and at most ``fps`` per wall
    second: each sample waits for its time; a late one is skipped, except the last."""
    if not (np.isfinite(speed) and speed > 0 and np.isfinite(fps) and fps > 0):
        raise ConfigError(f"speed and fps must be positive, got {speed}, {fps}")
    schedule = frame_schedule(time_s)  # every sample, unless that is too fast:
    if fps * speed < schedule.fps:
        schedule = frame_schedule(time_s, fps * speed)
    start = clock()
    for k, i in enumerate(schedule.sample_indices):
        due = start + (time_s[i] - time_s[0]) / speed
        late = clock() - due
        if late < 0:
            sleep(-late)
        elif late > 1.0 / fps and k < schedule.n_frames - 1:
            continue
        yield int(i)


def play_live(
    meshcat: Meshcat,
    signals: Mapping[str, np.ndarray],
    meta: Mapping[str, Any],
    room: Room = DEFAULT_ROOM,
    *,
    speed: float = 1.0,
    fps: float = 30.0,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> int:
    """Move the drone through the log at ``speed`` × real time, ``fps`` updates per wall
    second at most (a frame is skipped when late); return the number of frames shown."""
    if not (np.isfinite(speed) and speed > 0 and np.isfinite(fps) and fps > 0):
        raise ConfigError(f"speed and fps must be positive, got {speed}, {fps}")
    scene = TiltQuadScene(meshcat, room, look=drone_look_from_meta(meta))
    reference = signals.get("reference")
    scene.build(None if reference is None else reference[:, 0:3], None)
    collision = find_collision(signals, meta, room)
    if collision is not None:
        scene.add_collision(collision.point_m, collision.obstacle)
    time_s, state = signals["time"], signals["state"]
    shown = 0
    for i in paced_samples(time_s, speed, fps, clock, sleep):
        scene.show(body_pose(state[i]), signals["tilt_angles"][i], signals["safety"][i, 1] > 0.5)
        scene.set_trail(state[: i + 1 : 4, 0:3])
        if collision is not None and i >= collision.index:
            scene.show_collision(True)
        meshcat.SetSimulationTime(float(time_s[i]))
        shown += 1
    return shown


def play_illumination_live(
    meshcat: Meshcat,
    signals: Mapping[str, np.ndarray],
    meta: Mapping[str, Any],
    *,
    speed: float = 1.0,
    fps: float = 30.0,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> int:
    """:func:`play_live` for an illumination log: drone, car, cone and spot move through it."""
    settings = scene_settings(meta)
    parts = parts_for_log(meshcat, signals, settings)
    state, pose, ellipse = signals["state"], signals["vehicle_pose"], signals["lit_ellipse"]
    gamma, lux = np.ravel(signals["off_nadir_angle"]), np.ravel(signals["illuminance"])
    target = signals.get("illumination_target", pose[:, :3])
    shown = 0
    for i in paced_samples(signals["time"], speed, fps, clock, sleep):
        dim = bool(lux[i] < settings["min_illuminance_lx"])
        parts.show(state[i], pose[i], target[i], ellipse[i], float(gamma[i]), dim)
        meshcat.SetSimulationTime(float(signals["time"][i]))
        shown += 1
    return shown


def _publish(
    meshcat: Meshcat,
    signals: Mapping[str, np.ndarray],
    meta: Mapping[str, Any],
    **options: Any,
) -> RecordingSummary:
    """The run's recording (and HTML) for either log kind."""
    if meta.get("kind") == "illumination":
        return publish_illumination_run(meshcat, signals, meta, **options)
    return publish_run(meshcat, signals, meta, **options)


def export_html(
    log_path: str | os.PathLike[str],
    html_path: str | os.PathLike[str],
    *,
    meshcat: Meshcat | None = None,
    fps: float | None = None,
) -> RecordingSummary:
    """Write ``html_path`` for a saved log, exactly as a run writes its replay.html."""
    signals, meta = load_replay_log(log_path)
    return _publish(meshcat, signals, meta, html_path=html_path, fps=fps)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="replay.py", description="Replay a saved run (log.npz) in Meshcat, or export HTML."
    )
    p.add_argument("log", help="path to a run's log.npz")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument("--html", metavar="FILE", help="write the offline replay HTML here and exit")
    p.add_argument("--port", type=int, default=None, help="Meshcat port (default: first free)")
    p.add_argument("--fps", type=float, default=None, help="frames/s of the recorded animation")
    p.add_argument("--wait", type=float, default=20.0, help="seconds to wait for a browser")
    p.add_argument(
        "--no-hold", action="store_true", help="exit after playing (default: serve until Ctrl-C)"
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: exit code 0 on success, 2 for a bad argument or log file."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        if not (np.isfinite(args.speed) and args.speed > 0):
            raise ConfigError(f"--speed must be > 0, got {args.speed}")
        if args.port is not None and not 1 <= args.port <= 65535:
            raise ConfigError(f"--port must be in 1..65535, got {args.port}")
        signals, meta = load_replay_log(args.log)
        try:
            meshcat = make_meshcat(args.port)
        except RuntimeError as exc:
            raise ConfigError(f"cannot start Meshcat on port {args.port}: {exc}") from None
        if args.html:
            summary = _publish(meshcat, signals, meta, html_path=args.html, fps=args.fps)
            print(
                f"wrote {summary.html_path} ({summary.n_frames} frames, {summary.duration_s:.2f} s)"
            )
            return 0
    except ConfigError as exc:
        print(f"replay.py: error: {exc}", file=sys.stderr)
        return 2
    print(f"Meshcat: {meshcat.web_url()}", flush=True)
    deadline = time.monotonic() + max(args.wait, 0.0)
    while meshcat.GetNumActiveConnections() == 0 and time.monotonic() < deadline:
        time.sleep(0.1)
    play = play_illumination_live if meta.get("kind") == "illumination" else play_live
    shown = play(meshcat, signals, meta, speed=args.speed)
    _publish(meshcat, signals, meta, fps=args.fps)  # leaves play controls in the viewer
    print(f"played {shown} frames; the recorded animation is in the viewer's Animations menu")
    if not args.no_hold:
        print("serving until Ctrl-C", flush=True)
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return 0

"""``explorekit replay RUN_DIR``: an animation of a finished run, one frame per decision.

A run folder keeps its resolved config, seed and decision log, and an episode is deterministic (the same
config and seed give a byte-identical ``decisions.jsonl``), so the replay runs the episode again from
``result.json`` and draws every decision as it is taken: the known map, the trajectory and the robot, every
frontier coloured by its utility u(f) with the chosen one ringed, and the saliency areas tinted by S.
Each replayed goal is checked against ``decisions.jsonl``; a replay that departs from it (the code or the
checkpoint changed since the run) is a ``ReplayError`` naming the decision. Frames are written as a GIF
(Pillow), or as an MP4 through OpenCV's own encoder.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from explorekit.config import resolve
from explorekit.engine.grid import FREE, OCCUPIED
from explorekit.experiments.tracking import config_label
from explorekit.plugins import default_registry
from explorekit.results import RESULT_FILE
from explorekit.runner import Episode, View, build_components
from explorekit.utility import FrontierScores

DECISIONS_FILE = "decisions.jsonl"
MAX_SIDE_PX = 480


class ReplayError(ValueError):
    """A run folder that cannot be replayed: files missing, or a replay that departs from its decision log."""


@dataclass(frozen=True)
class Frame:
    """What one decision showed: the known grid, the robot, the frontiers with their u(f), the choice and S."""

    decision: int
    known: np.ndarray
    robot_cell: tuple[int, int]
    centroids: list[tuple[int, int]]
    utilities: np.ndarray
    chosen: int
    saliency: np.ndarray | None
    time_s: float
    coverage: float


def saliency_on_grid(view: View, shape: tuple[int, int]) -> np.ndarray | None:
    """S of every grid cell (its area's value; 0 outside the areas and the image), or None without saliency."""
    sal = view.saliency
    if sal is None or not sal.area_values.size or float(sal.area_values.max()) <= 0.0:
        return None
    t = sal.transform
    rows, cols = t.cells_to_pixels(np.arange(shape[0]), np.arange(shape[1]))
    inside = ((rows >= 0) & (rows < t.size[0]))[:, None] & ((cols >= 0) & (cols < t.size[1]))[None, :]
    labels = sal.labels[np.clip(rows, 0, t.size[0] - 1)[:, None], np.clip(cols, 0, t.size[1] - 1)[None, :]]
    return np.where(inside, sal.area_values[labels], 0.0)


class RecordingEpisode(Episode):
    """An episode that keeps a ``Frame`` of every decision it logs (the frame of the map it decided on)."""

    def __init__(self, *args: Any, every: int = 1, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.every, self.frames, self.goals = every, [], []
        self.pending: Frame | None = None

    def frontier_scores(self, view: View) -> FrontierScores:
        scores = super().frontier_scores(view)
        self.pending = None
        if view.decision % self.every == 0:
            known = view.observation.known
            self.pending = Frame(view.decision, known.data.copy(), view.robot_cell, [f.centroid_cell for f in view.frontiers],
                                 np.asarray(scores.u, dtype=float), scores.best, saliency_on_grid(view, known.shape),
                                 float(view.observation.time_s), float(view.coverage))
        return scores

    def record(self, view: View, goal: Any, step: Any, scores: dict[str, float], structure: tuple[Any, ...]) -> None:
        self.goals.append(list(goal.cell))
        if self.pending is not None:
            self.frames.append(self.pending)
        super().record(view, goal, step, scores, structure)


def replay_frames(run_dir: Path, every: int = 1) -> tuple[list[Frame], dict[str, Any]]:
    """Run the episode of ``run_dir`` again and return a frame of every ``every``-th decision and its result summary."""
    summary, logged = _read_run(run_dir)
    config = {**summary["config"], "runner": {**summary["config"].get("runner", {}), "progress": False, "overlay_every": 0}}
    registry = default_registry()
    spec = resolve(config, registry)
    parts = build_components(spec)
    with tempfile.TemporaryDirectory(prefix="explorekit-replay-") as folder:
        episode = RecordingEpisode(spec, parts, registry, Path(folder), every=every)
        episode.run({})
    for k, (ours, theirs) in enumerate(zip(episode.goals, logged)):
        if ours != theirs:
            raise ReplayError(f"{run_dir}: the replay departs from decisions.jsonl at decision {k} (goal {ours} against the "
                              f"logged {theirs}); the code or the checkpoint changed since the run")
    if len(episode.goals) != len(logged):
        raise ReplayError(f"{run_dir}: the replay took {len(episode.goals)} decisions, decisions.jsonl logs {len(logged)}")
    return episode.frames, summary


def _read_run(run_dir: Path) -> tuple[dict[str, Any], list[list[int]]]:
    for name in (RESULT_FILE, DECISIONS_FILE):
        if not (run_dir / name).is_file():
            raise ReplayError(f"{run_dir} is not a run folder: it has no {name}")
    summary = json.loads((run_dir / RESULT_FILE).read_text())
    with (run_dir / DECISIONS_FILE).open() as handle:
        logged = [json.loads(line)["goal_cell"] for line in handle if line.strip()]
    return summary, logged


def crop_box(frames: list[Frame]) -> tuple[slice, slice]:
    """The box of the cells known by the end, with a small margin: every frame is drawn in it."""
    known = frames[-1].known != -1
    rows, cols = np.flatnonzero(known.any(axis=1)), np.flatnonzero(known.any(axis=0))
    pad = 10
    return (slice(max(0, rows[0] - pad), min(known.shape[0], rows[-1] + pad + 1)),
            slice(max(0, cols[0] - pad), min(known.shape[1], cols[-1] + pad + 1)))


def draw_frame(frame: Frame, box: tuple[slice, slice], trail: list[tuple[int, int]], title: str) -> np.ndarray:
    """The RGB picture of one decision inside ``box``, at most ``MAX_SIDE_PX`` on its longer side, with a caption."""
    from matplotlib import colormaps

    known = frame.known[box]
    rgb = np.full((*known.shape, 3), 205, np.uint8)
    rgb[known == FREE] = 254
    rgb[known == OCCUPIED] = 0
    if frame.saliency is not None:
        s = frame.saliency[box]
        tint = (colormaps["magma"](np.clip(s / max(float(s.max()), 1e-9), 0, 1))[..., :3] * 255).astype(np.float64)
        inside = s > 0
        rgb[inside] = (0.55 * rgb[inside] + 0.45 * tint[inside]).astype(np.uint8)
    scale = MAX_SIDE_PX / max(known.shape)
    size = (max(1, round(known.shape[1] * scale)), max(1, round(known.shape[0] * scale)))
    image = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_NEAREST)

    def px(cell: tuple[int, int]) -> tuple[int, int]:
        return (round((cell[1] - box[1].start + 0.5) * scale), round((cell[0] - box[0].start + 0.5) * scale))

    if len(trail) > 1:
        cv2.polylines(image, [np.array([px(c) for c in trail], np.int32).reshape(-1, 1, 2)], False, (0, 90, 220), 1, cv2.LINE_AA)
    u = frame.utilities
    low, high = float(u.min()), float(u.max())
    colours = colormaps["viridis"]((u - low) / (high - low) if high > low else np.ones_like(u))[:, :3] * 255
    for k, (cell, colour) in enumerate(zip(frame.centroids, colours)):
        cv2.circle(image, px(cell), 4, tuple(int(v) for v in colour), -1, cv2.LINE_AA)
        cv2.circle(image, px(cell), 4, (0, 0, 0), 1, cv2.LINE_AA)
        if k == frame.chosen:
            cv2.circle(image, px(cell), 8, (230, 0, 0), 2, cv2.LINE_AA)
    cv2.circle(image, px(frame.robot_cell), 4, (230, 0, 0), -1, cv2.LINE_AA)
    caption = np.full((34, image.shape[1], 3), 255, np.uint8)
    text = f"{title}  decision {frame.decision}  t={frame.time_s:.0f} s  coverage {100 * frame.coverage:.1f}%"
    cv2.putText(caption, text, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (0, 0, 0), 1, cv2.LINE_AA)
    legend = "dots: frontiers by u(f), yellow high; red ring: chosen; red: robot; blue: path" + \
        ("; tint: saliency S" if frame.saliency is not None else "")
    cv2.putText(caption, legend, (4, 29), cv2.FONT_HERSHEY_SIMPLEX, 0.32, (60, 60, 60), 1, cv2.LINE_AA)
    return np.concatenate([caption, image], axis=0)


def write_animation(frames: list[np.ndarray], path: Path, fps: float) -> Path:
    """Write RGB frames as a GIF (Pillow) or, for ``.mp4``, through OpenCV's encoder; returns ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".mp4":
        height, width = frames[0].shape[:2]
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width + width % 2, height + height % 2))
        if not writer.isOpened():
            raise ReplayError(f"OpenCV cannot write MP4 here; write a GIF instead (--out {path.with_suffix('.gif')})")
        for rgb in frames:
            writer.write(cv2.cvtColor(np.pad(rgb, ((0, height % 2), (0, width % 2), (0, 0)), constant_values=255), cv2.COLOR_RGB2BGR))
        writer.release()
        return path
    if path.suffix.lower() != ".gif":
        raise ReplayError(f"--out {path}: the animation is a .gif or an .mp4")
    from PIL import Image

    images = [Image.fromarray(rgb).quantize(colors=128, method=Image.Quantize.MEDIANCUT) for rgb in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
    return path


def replay(run_dir: Path, out: Path | None = None, every: int | None = None, fps: float = 8.0, max_frames: int = 200) -> Path:
    """Replay ``run_dir`` into an animation (default ``RUN_DIR/replay.gif``), one frame every ``every`` decisions
    (default: enough for at most ``max_frames`` frames)."""
    run_dir = Path(run_dir)
    _, logged = _read_run(run_dir)
    if not logged:
        raise ReplayError(f"{run_dir}: decisions.jsonl logs no decision, so there is nothing to animate")
    every = every or max(1, math.ceil(len(logged) / max_frames))
    if every < 1:
        raise ReplayError(f"--every {every}: give a whole number of decisions ≥ 1")
    frames, summary = replay_frames(run_dir, every)
    box = crop_box(frames)
    title = f"{summary['map_id']} {config_label(summary['config'])} seed {summary['seed']}"
    trail: list[tuple[int, int]] = []
    pictures = []
    for frame in frames:
        trail.append(frame.robot_cell)
        pictures.append(draw_frame(frame, box, trail, title))
    return write_animation(pictures, out or run_dir / "replay.gif", fps)


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="explorekit replay", description=__doc__)
    parser.add_argument("run_dir", help="a run folder (result.json, decisions.jsonl)")
    parser.add_argument("--out", default=None, help="the animation file, .gif or .mp4 (default: RUN_DIR/replay.gif)")
    parser.add_argument("--every", type=int, default=None, help="one frame every N decisions (default: at most 200 frames)")
    parser.add_argument("--fps", type=float, default=8.0, help="frames per second (default 8)")
    args = parser.parse_args(argv)
    path = replay(Path(args.run_dir), Path(args.out) if args.out else None, args.every, args.fps)
    print(f"replay written to {path}")

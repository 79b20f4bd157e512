"""Videos of an episode: the camera's view along its whole path, with the overlays at decisions.

Two parts:

- :class:`EpisodeVideo` writes frames to an MP4 (H.264 through the ``ffmpeg`` binary that
  ``imageio-ffmpeg`` ships) or, where no encoder is present, to a GIF. Any source of frames can
  feed it, e.g. a real camera during a run.
- :func:`render_episode_video` makes the video of a simulated episode after the fact, from its
  folder alone: the world is built again from the record (scene, robot, seed give the same
  objects; :func:`apvlm.app.worlds.make_world` builds it),
  the camera pose is interpolated along the recorded path, and each frame is rendered. Recorded
  images (the view and the overlay the policy saw) are shown as stills at each decision point.

Along a motion the position follows the recorded camera path (by arc length) and the
orientation is slerped between the two step poses; the arm is posed by IK for each frame (the
solution nearest the previous frame's configuration) so that what the wrist camera would see of
the robot is drawn. Frames are sampled at the video's rate over the motion's recorded duration, so one second
of video is one second of robot motion.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from apvlm.records.episode import StepRecord, read_episode
from apvlm.records.errors import RecordError, RecordVersionError
from apvlm.viewer.errors import VideoError

__all__ = [
    "EpisodeVideo",
    "VideoResult",
    "render_episode_video",
    "encoder_available",
    "motion_frame_count",
    "caption",
    "VIDEO_NAME",
]

VIDEO_NAME = "episode.mp4"


def _imageio():
    try:
        import imageio.v2 as iio
    except ImportError:
        raise VideoError("videos need imageio: pip install 'apvlm[video]' (imageio and imageio-ffmpeg)") from None
    return iio


def encoder_available() -> bool:
    """Whether an MP4 encoder (the ``ffmpeg`` binary of imageio-ffmpeg) is present."""
    try:
        import imageio_ffmpeg

        return Path(imageio_ffmpeg.get_ffmpeg_exe()).is_file()
    except Exception:
        return False


class EpisodeVideo:
    """A video file being written, frame by frame: into a hidden file beside it, renamed to it
    when finished, so that a failed write leaves no part of a video.

    Args:
        path: Target file; ``.mp4`` (falls back to ``.gif`` beside it when no encoder is present)
            or ``.gif``.
        fps: Frame rate [frames/s].
        force_gif: Write a GIF even when an MP4 encoder exists.

    Attributes:
        path: The file actually written (its suffix says which format).
        frames: Frames written so far.
    """

    def __init__(self, path: str | Path, *, fps: float = 15.0, force_gif: bool = False) -> None:
        if fps <= 0:
            raise VideoError(f"fps must be positive, got {fps}")
        iio = _imageio()
        path = Path(path)
        gif = force_gif or path.suffix.lower() == ".gif" or not encoder_available()
        self.path = path.with_suffix(".gif") if gif else path.with_suffix(".mp4")
        self.fps = float(fps)
        self.frames = 0
        self._size: tuple[int, int] | None = None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._partial = self.path.with_name(f".{self.path.stem}.partial-{os.getpid()}{self.path.suffix}")
        if gif:
            # GIF frame durations are in milliseconds for the pillow plugin.
            self._writer = iio.get_writer(self._partial, mode="I", duration=1000.0 / self.fps, loop=0)
        else:
            # macro_block_size=1 keeps 640 x 480 and other sizes as they are; yuv420p plays everywhere.
            self._writer = iio.get_writer(
                self._partial,
                fps=self.fps,
                codec="libx264",
                quality=7,
                macro_block_size=1,
                pixelformat="yuv420p",
                ffmpeg_log_level="error",
            )

    def add(self, rgb: np.ndarray) -> None:
        """Append one frame: (H, W, 3) uint8 RGB, the same size as the first frame.

        Raises:
            VideoError: The frame is of another size, or the file could not be written.
        """
        rgb = np.ascontiguousarray(rgb[..., :3], dtype=np.uint8)
        size = rgb.shape[:2]
        if self._size is None:
            self._size = size
        elif size != self._size:
            raise VideoError(
                f"frame {self.frames} is {size[1]} x {size[0]} px, the video is {self._size[1]} x {self._size[0]} px"
            )
        try:
            self._writer.append_data(rgb)
        except OSError as error:
            self._partial.unlink(missing_ok=True)
            raise self._failed(error) from None
        self.frames += 1

    def hold(self, rgb: np.ndarray, seconds: float) -> int:
        """Show ``rgb`` for ``seconds`` [s] (at least one frame); returns the frames added."""
        n = max(1, int(round(seconds * self.fps)))
        for _ in range(n):
            self.add(rgb)
        return n

    def close(self) -> Path:
        """Finish the file; returns its path.

        Raises:
            VideoError: The file could not be written (one line naming it).
        """
        try:
            self._writer.close()
            # imageio does not look at ffmpeg's exit code: a video ffmpeg could not write is no file
            if not self._partial.is_file() or self._partial.stat().st_size == 0:
                raise self._failed(None)
            os.replace(self._partial, self.path)
        except OSError as error:
            raise self._failed(error) from None
        finally:
            self._partial.unlink(missing_ok=True)
        return self.path

    def _failed(self, error: OSError | None) -> VideoError:
        """One line for a write that failed. ffmpeg's broken pipe, or its silent exit, says only
        that the encoder stopped (ffmpeg printed why); pillow's and the rename's errors say why."""
        reason = "the encoder stopped" if error is None else error.strerror or str(error).splitlines()[0]
        return VideoError(f"cannot write the video {self.path}: {reason}")

    def __enter__(self) -> EpisodeVideo:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        if exc_type is None:
            self.close()
            return
        try:  # the video was not finished: none of it is kept
            self._writer.close()
        except OSError:
            pass
        finally:
            self._partial.unlink(missing_ok=True)


@dataclass(frozen=True)
class VideoResult:
    """What :func:`render_episode_video` wrote.

    Attributes:
        path: The video file (``.mp4``, or ``.gif`` without an encoder).
        frames: Total frames.
        rendered_frames: Frames rendered along the motions (the rest are held stills).
        fps: Frame rate [frames/s].
    """

    path: Path
    frames: int
    rendered_frames: int
    fps: float


def motion_frame_count(duration_s: float, fps: float) -> int:
    """Frames rendered for one motion of ``duration_s`` [s] at ``fps``: one per 1/fps s, at least one."""
    return max(1, int(round(duration_s * fps)))


def caption(rgb: np.ndarray, text: str) -> np.ndarray:
    """``rgb`` with ``text`` on a dark band at the bottom (a newcomer should not need the page to follow)."""
    out = rgb.copy()
    h, w = out.shape[:2]
    band = max(22, h // 16)
    out[h - band :] = (out[h - band :].astype(np.float32) * 0.35).astype(np.uint8)
    scale = band / 40.0
    while scale > 0.3 and cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0] > w - 16:
        scale -= 0.03
    cv2.putText(out, text, (8, h - int(band * 0.3)), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def _read_rgb(path: Path) -> np.ndarray | None:
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    return None if bgr is None else cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def _segments(trajectory: np.ndarray, lengths: list[float]) -> list[Callable[[np.ndarray], np.ndarray]]:
    """Split the recorded path (N, 3) [m] into one piece per motion, by the motions' lengths [m].

    Each piece maps fractions in [0, 1] of its motion to (F, 3) positions [m] along the path
    (the camera's speed along the path is taken as constant within a motion).
    """
    if len(trajectory) < 2:
        trajectory = np.vstack([trajectory, trajectory]) if len(trajectory) else np.zeros((2, 3))
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(trajectory, axis=0), axis=1))])
    pieces, start = [], 0.0
    for length in lengths:
        end = start + length
        pieces.append(np.array([start, min(end, arc[-1])]))
        start = end
    return [_resample(trajectory, arc, a, b) for a, b in pieces]


def _resample(trajectory: np.ndarray, arc: np.ndarray, a: float, b: float) -> Callable[[np.ndarray], np.ndarray]:
    def at(fractions: np.ndarray) -> np.ndarray:
        s = a + (b - a) * np.asarray(fractions, dtype=float)
        return np.column_stack([np.interp(s, arc, trajectory[:, k]) for k in range(3)])

    return at


def _step_text(step: StepRecord) -> str:
    a = step.analysis
    if a is None:
        return "no verdict"
    return f"answerable: '{a.answer}' ({a.confidence:.2f})" if a.answerable else "not answerable"


def render_episode_video(
    episode_dir: str | Path,
    *,
    fps: float = 15.0,
    out: str | Path | None = None,
    view_s: float = 0.8,
    overlay_s: float = 1.5,
    end_s: float = 2.0,
    captions: bool = True,
    force_gif: bool = False,
) -> VideoResult:
    """Write the video of a simulated episode from its folder (``episode.json`` and step images).

    Per step: the recorded view for ``view_s``, the overlay the policy saw for ``overlay_s``
    (when the policy was asked), then the motion to the next step rendered at ``fps`` over its
    recorded duration; the last view is held for ``end_s``.

    Args:
        episode_dir: A folder written by ``apvlm run --out``.
        fps: Frame rate [frames/s].
        out: Video path; ``episode_dir/episode.mp4`` by default.
        view_s: How long each recorded view is shown [s].
        overlay_s: How long each overlay is shown [s].
        end_s: How long the last view is shown [s].
        captions: Write what happens on each frame.
        force_gif: Write a GIF even when an MP4 encoder exists.

    Raises:
        RecordVersionError: The record was written in another schema version.
        VideoError: The folder has no readable episode record, imageio is missing, or the video
            could not be written.
    """
    from apvlm.app.worlds import make_world
    from apvlm.core.geometry import make_transform, slerp
    from apvlm.core.scene import load_scene

    folder = Path(episode_dir)
    try:
        record = read_episode(folder)
    except RecordVersionError:
        raise
    except RecordError as error:
        raise VideoError(str(error)) from None
    steps = record.steps
    if not steps:
        raise VideoError(f"{folder / 'episode.json'} has no steps")
    if record.robot is None:
        raise VideoError(f"{folder / 'episode.json'} names no robot; a video needs the simulated arm it ran on")
    poses = [s.camera.matrix() for s in steps]
    moved = [(k, s.motion) for k, s in enumerate(steps) if s.motion is not None and s.motion.ok]
    paths = dict(zip([k for k, _ in moved], _segments(record.trajectory_array(), [m.length for _, m in moved])))
    label = f"{record.scene} | {record.action_space} | {record.vlm}"
    video = EpisodeVideo(out if out is not None else folder / VIDEO_NAME, fps=fps, force_gif=force_gif)
    rendered = 0
    with make_world(load_scene(record.scene), record.robot, seed=record.seed) as world:
        size = (world.intrinsics.height, world.intrinsics.width)
        try:
            for k, step in enumerate(steps):
                view = _read_rgb(folder / step.view)
                if view is None or view.shape[:2] != size:
                    view = world.render_view(poses[k]).rgb
                text = f"step {k}: camera view - {_step_text(step)}"
                video.hold(
                    caption(view, f"{label} | {text}") if captions else view, end_s if k == len(steps) - 1 else view_s
                )
                overlay = _read_rgb(folder / step.overlay) if step.overlay else None
                if overlay is not None and overlay.shape[:2] == size:
                    chosen = step.action.description if step.action is not None else "no action"
                    video.hold(
                        caption(overlay, f"step {k}: grid shown to the policy -> {chosen}") if captions else overlay,
                        overlay_s,
                    )
                motion, action = step.motion, step.action
                if k in paths and k + 1 < len(steps) and motion is not None and action is not None:
                    n = motion_frame_count(motion.duration, fps)
                    fractions = (np.arange(n) + 1) / n
                    positions = paths[k](fractions)
                    for s, p in zip(fractions, positions):
                        T = make_transform(slerp(poses[k][:3, :3], poses[k + 1][:3, :3], float(s)), p)
                        world.pose_arm_for_drawing(T)
                        frame = world.render_view(T).rgb
                        video.add(
                            caption(frame, f"step {k} -> {k + 1}: moving to {action.description}")
                            if captions
                            else frame
                        )
                        rendered += 1
        finally:
            path = video.close()
    return VideoResult(path, video.frames, rendered, float(fps))

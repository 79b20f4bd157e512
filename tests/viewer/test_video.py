"""Episode videos: one frame per 1/fps s of each motion, stills at the decision points, MP4 or GIF."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from apvlm.app.run import RunOptions, run_one
from apvlm.episode.loop import AgentConfig
from apvlm.records.episode import EpisodeRecord, read_episode
from apvlm.viewer.errors import VideoError
from apvlm.viewer.video import EpisodeVideo, encoder_available, motion_frame_count, render_episode_video

iio = pytest.importorskip("imageio.v3", reason="videos need the optional extra: pip install 'apvlm[video]'")


@pytest.fixture(scope="module")
def episode(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("episode")
    # random wanders for its three iterations, so there are two motions and two overlays.
    run_one(
        RunOptions(
            scene="mug_inclined",
            method="3DD",
            vlm="random",
            seed=1,
            out=out,
            agent=AgentConfig(max_iterations=3, budget="verdicts"),
        )
    )
    return out


def _expected(record: EpisodeRecord, fps: float, view_s: float, overlay_s: float, end_s: float) -> tuple[int, int]:
    hold = lambda s: max(1, int(round(s * fps)))  # noqa: E731
    steps = record.steps
    total = rendered = 0
    for k, step in enumerate(steps):
        total += hold(end_s if k == len(steps) - 1 else view_s)
        if step.overlay and any(c.prompt_name == "policy" for c in step.calls):
            total += hold(overlay_s)
        if step.motion is not None and step.motion.ok:
            n = motion_frame_count(step.motion.duration, fps)
            total += n
            rendered += n
    return total, rendered


@pytest.mark.slow
def test_video_has_one_frame_per_rendered_step(episode, tmp_path):
    record = read_episode(episode)
    assert sum(1 for s in record.steps if s.motion is not None and s.motion.ok) >= 1
    fps = 10.0
    result = render_episode_video(episode, fps=fps, out=tmp_path / "ep.mp4", view_s=0.5, overlay_s=1.0, end_s=1.0)
    total, rendered = _expected(record, fps, 0.5, 1.0, 1.0)
    assert (result.frames, result.rendered_frames) == (total, rendered)
    frames = iio.imread(result.path)
    assert frames.shape == (total, 480, 640, 3)
    if encoder_available():
        assert result.path.suffix == ".mp4"
        assert iio.immeta(result.path)["fps"] == pytest.approx(fps)


@pytest.mark.slow
def test_motion_ends_where_the_next_view_was_taken(episode, tmp_path):
    """The last rendered frame of a motion shows what the camera recorded on arrival."""
    import cv2

    record = read_episode(episode)
    result = render_episode_video(
        episode, fps=5.0, out=tmp_path / "ep.gif", view_s=0.2, overlay_s=0.2, end_s=0.2, captions=False, force_gif=True
    )
    assert result.path.suffix == ".gif"
    frames = _gif_frames(result.path, 5.0)
    assert len(frames) == result.frames
    # Frame layout: view, overlay, motion frames, then the next view (a still of the recorded image).
    first_motion = motion_frame_count(record.steps[0].motion.duration, 5.0)
    arrived = frames[2 + first_motion - 1][..., :3].astype(int)
    recorded = cv2.cvtColor(cv2.imread(str(episode / record.steps[1].view)), cv2.COLOR_BGR2RGB).astype(int)
    # GIF palettes cost a little colour; a wrong pose would move the markers and objects entirely.
    assert np.abs(arrived - recorded).mean() < 6.0


def _gif_frames(path: Path, fps: float) -> np.ndarray:
    """A GIF's frames, one per 1/fps s: the writer merges a frame identical to the one before
    (the arrival at a view renders the recorded image exactly) into one of twice the duration."""
    from PIL import Image

    frames = iio.imread(path, index=None)
    with Image.open(path) as gif:
        durations = []
        for k in range(gif.n_frames):
            gif.seek(k)
            durations.append(gif.info["duration"])
    return np.repeat(frames, [round(d * fps / 1000.0) for d in durations], axis=0)


def test_episode_video_writer_checks_frames(tmp_path):
    with EpisodeVideo(tmp_path / "v.mp4", fps=4) as video:
        assert video.hold(np.zeros((48, 64, 3), np.uint8), 1.0) == 4
        with pytest.raises(VideoError, match="64 x 48"):
            video.add(np.zeros((40, 64, 3), np.uint8))
    assert len(iio.imread(video.path, index=None)) == 4
    with pytest.raises(VideoError, match="fps"):
        EpisodeVideo(tmp_path / "v.mp4", fps=0)


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_a_video_that_cannot_be_written_is_one_line_naming_it(tmp_path, suffix):
    path = tmp_path / f"v{suffix}"
    path.mkdir()  # its place is taken, as a full disk would refuse it
    if suffix == ".mp4" and not encoder_available():
        pytest.skip("no MP4 encoder: the writer makes a GIF")
    with pytest.raises(VideoError) as caught, EpisodeVideo(path, fps=4) as video:
        video.hold(np.zeros((48, 64, 3), np.uint8), 1.0)
    assert str(caught.value) == f"cannot write the video {path}: Is a directory"
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no part of a video left beside it


def test_missing_record_is_a_video_error(tmp_path):
    with pytest.raises(VideoError, match="episode.json"):
        render_episode_video(tmp_path)


def test_old_record_is_a_version_error(tmp_path):
    from apvlm.records.errors import RecordVersionError

    (tmp_path / "episode.json").write_text('{"scene": "mug_inclined", "steps": []}', encoding="utf-8")
    with pytest.raises(RecordVersionError, match="version 1"):
        render_episode_video(tmp_path)

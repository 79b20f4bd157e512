"""``apvlm scenes --render DIR``: the packaged scenes rendered from the home view, the goal view and the side;
with ``--set NAME``, a benchmark set's contact sheets.

For each packaged scene: what the wrist camera sees at home (the target should not be
identifiable), what it sees after the arm moved to the goal view (it should be), and a
third-person view of the set-up; plus a contact sheet of all of them.

For a benchmark set (:mod:`apvlm.core.bench_sets`), what a VLM is shown: each scene's home view
beside its best view (the trial's reference view, :func:`apvlm.episode.reference.best_view`:
the reachable pose of the 3Dx lattice that shows the target best), the arm moved there, each
pair captioned with the scene's name and query; one sheet per tier, ``SET_TIER.jpg``.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from apvlm.app.worlds import make_world
from apvlm.core.bench_sets import set_scenes
from apvlm.core.files import write_image
from apvlm.core.geometry import look_at_rotation, make_transform
from apvlm.core.scene import load_scene, packaged_scenes
from apvlm.episode.reference import best_view

__all__ = ["render_scenes", "render_set", "overview_pose", "SHEET_COLUMNS"]

SHEET_COLUMNS = 4
"""Scenes per row of a benchmark set's contact sheet."""


def overview_pose() -> np.ndarray:
    """A third-person camera pose (4, 4) showing the arm and the table from the front-left."""
    eye = np.array([-0.85, 1.25, 0.85])
    return make_transform(look_at_rotation(eye, np.array([0.0, 0.35, 0.15])), eye)


def _label(image: np.ndarray, text: str) -> np.ndarray:
    out = image.copy()
    scale = image.shape[0] / 480.0
    for colour, thickness in (((0, 0, 0), 4), ((255, 255, 255), 1)):
        cv2.putText(
            out,
            text,
            (int(10 * scale), int(30 * scale)),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.7 * scale,
            colour,
            max(1, int(thickness * scale)),
            cv2.LINE_AA,
        )
    return out


def render_scenes(out: Path, *, robot: str = "panda") -> Iterator[str]:
    """Render every packaged scene into ``out``; yields one line of findings per scene.

    Raises:
        OSError: An image could not be written (naming it); the images before it stay.
    """
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in packaged_scenes():
        with make_world(load_scene(name), robot) as world:
            home = world.observe().rgb
            home_px = world.target_pixels()
            overview = world.render_view(overview_pose()).rgb
            motion = world.move_camera(world.T_base_goal)
            goal = world.observe().rgb if motion.ok else np.zeros_like(home)
            goal_px = world.target_pixels() if motion.ok else 0
            need = world.answerable_pixels
        images = {"home": home, "goal": goal, "overview": overview}
        for view, image in images.items():
            write_image(out / f"{name}_{view}.png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        rows.append(
            np.hstack(
                [
                    _label(home, f"{name}: home, target {home_px} px"),
                    _label(goal, f"goal view, target {goal_px} px"),
                    _label(overview, f"{robot}, overview"),
                ]
            )
        )
        reached = "reached" if motion.ok else f"NOT reached ({motion.reason})"
        yield (
            f"{name:18s} target px at home {home_px:5d}, at goal {goal_px:5d} (identifiable from {need}); "
            f"goal view {reached}, camera path {motion.length:.2f} m"
        )
    sheet = np.vstack(rows)
    sheet = cv2.resize(sheet, (sheet.shape[1] // 2, sheet.shape[0] // 2), interpolation=cv2.INTER_AREA)
    write_image(out / "contact_sheet.png", cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))


def _caption(lines: list[str], width: int) -> np.ndarray:
    """A dark bar (N, width, 3) with one row of white text per line, each shrunk to fit the width."""
    row = 28
    bar = np.full((row * len(lines) + 6, width, 3), 30, dtype=np.uint8)
    for i, text in enumerate(lines):
        scale = 0.6 if i == 0 else 0.5
        size = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0]
        scale *= min(1.0, (width - 12) / size)
        cv2.putText(bar, text, (6, row * (i + 1) - 6), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return bar


def _sheet(tiles: list[np.ndarray]) -> np.ndarray:
    """The tiles (all of one shape) in rows of :data:`SHEET_COLUMNS`, the last row padded with black."""
    blank = np.zeros_like(tiles[0])
    padded = tiles + [blank] * (-len(tiles) % SHEET_COLUMNS)
    rows = [np.hstack(padded[i : i + SHEET_COLUMNS]) for i in range(0, len(padded), SHEET_COLUMNS)]
    return np.vstack(rows)


def render_set(out: Path, name: str, *, robot: str = "panda", root: Path | None = None) -> Iterator[str]:
    """Write the contact sheets of the benchmark set ``name`` into ``out`` (see the module docs);
    yields one line of findings per scene, then one per sheet written.

    Args:
        out: The folder (created if need be).
        name: The set (``apvlm-bench-v1``).
        robot: The robot the views are taken with.
        root: Where the sets are (default: the packaged ones).

    Raises:
        SceneError: No such set, or its manifest refuses a scene.
        OSError: A sheet could not be written (naming it); the sheets before it stay.
    """
    out.mkdir(parents=True, exist_ok=True)
    tiles: dict[str, list[np.ndarray]] = defaultdict(list)
    for scene_name, path in set_scenes(name, root=root).items():
        scene = load_scene(path)
        with make_world(scene, robot) as world:
            home = world.observe().rgb
            home_px = world.target_pixels()
            reference = best_view(world, world, cache=False)
            motion = world.move_camera(reference.T_base_cam) if reference is not None else None
            reached = motion is not None and motion.ok
            best = world.observe().rgb if reached else np.zeros_like(home)
            best_px = world.target_pixels() if reached else 0
            need = world.answerable_pixels
        half = (home.shape[1] // 2, home.shape[0] // 2)
        pair = np.hstack([cv2.resize(image, half, interpolation=cv2.INTER_AREA) for image in (home, best)])
        if reference is None:
            where = "no best view"
        else:
            where = f"best view {reference.action}" + ("" if reached else " NOT reached")
        caption = [
            f"{scene_name.partition('/')[2]}: {scene.query}",
            f"left: home, target {home_px} px; right: {where}, {best_px} px (identifiable from {need})",
        ]
        tiles[scene.tier or "untiered"].append(np.vstack([_caption(caption, pair.shape[1]), pair]))
        yield (
            f"{scene_name:24s} {scene.tier or 'untiered':8s} target px at home {home_px:5d}, "
            f"{where}: {best_px:5d} (identifiable from {need})"
        )
    for tier, row in tiles.items():
        path = out / f"{name}_{tier}.jpg"  # renders of 60 scenes: a JPEG is a third of the PNG
        write_image(path, cv2.cvtColor(_sheet(row), cv2.COLOR_RGB2BGR))
        yield f"{tier}: {len(row)} scenes on {path}"

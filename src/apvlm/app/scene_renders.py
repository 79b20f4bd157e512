"""``apvlm scenes --render DIR``: the packaged scenes rendered from the home view, the goal view and the side.

For each packaged scene: what the wrist camera sees at home (the target should not be
identifiable), what it sees after the arm moved to the goal view (it should be), and a
third-person view of the set-up; plus a contact sheet of all of them.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from apvlm.app.worlds import make_world
from apvlm.core.files import write_image
from apvlm.core.geometry import look_at_rotation, make_transform
from apvlm.core.scene import load_scene, packaged_scenes

__all__ = ["render_scenes", "overview_pose"]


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

"""A rerun recording (``.rrd``) of an episode, for looking at it in 3D with the rerun viewer.

Needs the optional extra ``rerun`` (``pip install 'apvlm[rerun]'``); written straight to a file,
so no viewer has to run. Open it with ``rerun episode.rrd``.

Entities (base frame, metres, z up):

- ``world/scene/<body>/<geom>``: the table, marker cards and objects as boxes, cylinders,
  capsules and ellipsoids, from the MuJoCo model of the episode's scene and seed (the robot's
  meshes are left out).
- ``world/grid/vertices`` and ``world/grid/lines``: the action space's grid, labelled.
- ``world/trajectory``: the camera's whole path; ``world/visited``: the step positions.
- ``world/goal``: the goal view as a camera frustum.
- ``world/steps/step_XX`` (static): each step's camera frustum with its image.
- On the ``step`` timeline: ``world/camera`` (the current camera and its view), ``overlay`` (the
  grid the policy saw) and ``notes`` (the analyzer's verdict and the policy's action).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from apvlm.viewer.errors import RerunExportError

__all__ = ["write_rerun_recording", "RRD_NAME"]

RRD_NAME = "episode.rrd"


def _rerun():
    try:
        import rerun as rr
    except ImportError:
        raise RerunExportError("rerun recordings need the rerun SDK: pip install 'apvlm[rerun]'") from None
    return rr


def _quat_xyzw(quat_wxyz: list[float]) -> list[float]:
    w, x, y, z = quat_wxyz
    return [x, y, z, w]


def _geom_colour(model: Any, g: int) -> list[int]:
    rgba = model.geom_rgba[g]
    matid = model.geom_matid[g]
    # A geom without its own colour keeps MuJoCo's default grey and takes its material's.
    if matid >= 0 and np.allclose(rgba, [0.5, 0.5, 0.5, 1.0]):
        rgba = model.mat_rgba[matid]
    return [int(round(255 * c)) for c in rgba]


def _log_scene(rr: Any, rec: Any, world: Any) -> int:
    """Log the table, markers and objects; returns the number of geoms logged."""
    import mujoco

    model, data = world.model, world.data
    mujoco.mj_forward(model, data)
    robot = world.built.robot_bodies
    count = 0
    for g in range(model.ngeom):
        body = int(model.geom_bodyid[g])
        if body in robot:
            continue
        kind = int(model.geom_type[g])
        size = model.geom_size[g]
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom_{g}"
        body_name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or "world"
        path = f"world/scene/{body_name.replace('/', '_')}/{name.replace('/', '_')}"
        pos = data.geom_xpos[g]
        R = data.geom_xmat[g].reshape(3, 3)
        from apvlm.core.geometry import matrix_to_quat

        quat = rr.Quaternion(xyzw=_quat_xyzw(list(matrix_to_quat(R))))
        colour = _geom_colour(model, g)
        if kind == mujoco.mjtGeom.mjGEOM_BOX:
            archetype = rr.Boxes3D(centers=[pos], half_sizes=[size], quaternions=[quat], colors=[colour],
                                   fill_mode="solid")
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            archetype = rr.Cylinders3D(centers=[pos], radii=[size[0]], lengths=[2 * size[1]], quaternions=[quat],
                                       colors=[colour], fill_mode="solid")
        elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            archetype = rr.Capsules3D(translations=[pos], radii=[size[0]], lengths=[2 * size[1]],
                                      quaternions=[quat], colors=[colour])
        elif kind in (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_ELLIPSOID):
            radii = [size[0]] * 3 if kind == mujoco.mjtGeom.mjGEOM_SPHERE else size
            archetype = rr.Ellipsoids3D(centers=[pos], half_sizes=[radii], quaternions=[quat], colors=[colour],
                                        fill_mode="solid")
        else:
            continue  # the floor plane and anything else without a closed shape
        rec.log(path, archetype, static=True)
        count += 1
    return count


def _log_camera(rr: Any, rec: Any, path: str, pose: dict[str, Any], intrinsics: Any, *, static: bool,
                image: Path | None = None, colour: list[int] | None = None) -> None:
    rec.log(path, rr.Transform3D(translation=pose["position"], quaternion=rr.Quaternion(xyzw=_quat_xyzw(pose["quat_wxyz"]))),
            static=static)
    rec.log(path, rr.Pinhole(image_from_camera=intrinsics.K, resolution=[intrinsics.width, intrinsics.height],
                             camera_xyz=rr.ViewCoordinates.RDF, image_plane_distance=0.08,
                             color=colour), static=static)
    if image is not None and image.is_file():
        rec.log(f"{path}/image", rr.EncodedImage(path=image), static=static)


def _notes(step: dict[str, Any]) -> str:
    a = step.get("analysis") or {}
    lines = [f"## Step {step.get('index')}: {step.get('outcome')}", ""]
    lines.append(f"**Analyzer:** {'answerable, ' + repr(a.get('answer')) if a.get('answerable') else 'not answerable'}"
                 f" (confidence {float(a.get('confidence', 0)):.2f}): {a.get('reasoning', '')}" if a else "**Analyzer:** no verdict")
    action = step.get("action")
    if action:
        lines.append(f"\n**Policy:** {action.get('description')}, rot_x {action.get('rot_x_deg')} deg, "
                     f"rot_y {action.get('rot_y_deg')} deg -> {np.round(action.get('position'), 3).tolist()} m")
    for attempt in step.get("attempts") or []:
        lines.append(f"- {attempt}")
    for call in step.get("calls") or []:
        lines.append(f"\n**{call.get('prompt_name')} reply** ({call.get('outcome')}):\n\n```\n{call.get('reply_text')}\n```")
    return "\n".join(lines)


def write_rerun_recording(episode_dir: str | Path, *, out: str | Path | None = None,
                          include_scene: bool = True) -> Path:
    """Write the episode's rerun recording, ``episode_dir/episode.rrd`` by default; returns its path.

    Args:
        episode_dir: A folder written by ``apvlm run --out``.
        out: Where to write the ``.rrd`` instead.
        include_scene: Rebuild the simulated scene for the table and objects (needs MuJoCo; a
            real-robot episode would pass False).

    Raises:
        RerunExportError: rerun-sdk is missing or the folder has no readable episode record.
    """
    rr = _rerun()
    from apvlm.episode.actions import ACTION_SPACES, make_grid
    from apvlm.perception.camera import Intrinsics
    from apvlm.perception.marker_layout import default_layout

    folder = Path(episode_dir)
    try:
        record = json.loads((folder / "episode.json").read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise RerunExportError(f"cannot read {folder / 'episode.json'}: {exc}") from None
    path = Path(out) if out is not None else folder / RRD_NAME
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream("apvlm", recording_id=f"{record.get('scene')}-{record.get('action_space')}-"
                                                   f"{record.get('vlm')}-s{record.get('seed')}")
    rec.save(str(path))
    try:
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        intrinsics = Intrinsics.from_fovy(width=640, height=480, fovy_deg=42.5)
        if include_scene:
            from apvlm.core.scene import load_scene
            from apvlm.world.sim.world import SimWorld

            with SimWorld(load_scene(record["scene"]), record.get("robot", "panda"), seed=record.get("seed")) as world:
                intrinsics = world.intrinsics
                _log_scene(rr, rec, world)
        space = ACTION_SPACES.get(str(record.get("action_space")))
        grid = make_grid(space, default_layout().reference.T_base_marker) if space is not None else None
        if grid is not None:
            rec.log("world/grid/vertices", rr.Points3D(grid.positions_base, labels=[v.label for v in grid.vertices],
                                                       radii=0.004, colors=[[120, 130, 140]]), static=True)
            rec.log("world/grid/lines", rr.LineStrips3D([grid.positions_base[list(e)] for e in grid.edges()],
                                                        radii=0.001, colors=[[150, 160, 170]]), static=True)
        trajectory = np.asarray(record.get("trajectory") or [], dtype=float).reshape(-1, 3)
        if len(trajectory) > 1:
            rec.log("world/trajectory", rr.LineStrips3D([trajectory], radii=0.003, colors=[[31, 111, 209]]),
                    static=True)
        steps = record.get("steps") or []
        positions = [s["camera"]["position"] for s in steps if s.get("camera")]
        if positions:
            rec.log("world/visited", rr.Points3D(positions, labels=[f"step {s.get('index')}" for s in steps if s.get("camera")],
                                                 radii=0.01, colors=[[31, 111, 209]]), static=True)
        if record.get("goal"):
            _log_camera(rr, rec, "world/goal", record["goal"], intrinsics, static=True, colour=[26, 150, 65])
        for step in steps:
            if not step.get("camera"):
                continue
            index = int(step.get("index", 0))
            view = folder / step["view"] if step.get("view") else None
            _log_camera(rr, rec, f"world/steps/step_{index:02d}", step["camera"], intrinsics, static=True, image=view)
            rec.set_time("step", sequence=index)
            _log_camera(rr, rec, "world/camera", step["camera"], intrinsics, static=False, image=view)
            if step.get("overlay") and (folder / step["overlay"]).is_file():
                rec.log("overlay", rr.EncodedImage(path=folder / step["overlay"]))
            rec.log("notes", rr.TextDocument(_notes(step), media_type=rr.MediaType.MARKDOWN))
    finally:
        rec.flush()
        rec.disconnect()
    return path

"""Compiles a scene and a robot into one MuJoCo model.

The robot's MJCF is the root of the model, so its bodies keep their Menagerie names and its base
is the world frame (the base frame of docs/frames.md). Added to it: the table (top face at z = 0;
one flat colour, or a wood-grain or cloth texture as the scene's ``table`` says), the
nine ArUco marker cards, the scene's objects (static bodies named after the objects; a
catalogue kind's collision primitives in a hidden group, its look in drawn geoms that collide
with nothing), lights without shadows unless the camera asks for them (:class:`CameraConfig`'s
``shadows``: they cost several times a render on llvmpipe), the wrist camera with its housing
and an IK site in OpenCV axes, and one free camera that can be moved anywhere for renders from
arbitrary poses (fixed baseline views, the oracle's look-ahead).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import mujoco
import numpy as np

from apvlm.core.errors import ConfigError
from apvlm.core.geometry import euler_xyz_to_matrix, make_transform, matrix_to_quat, quat_to_matrix
from apvlm.core.scene_rules import TABLE_X, TABLE_Y
from apvlm.perception.camera import opencv_to_mujoco
from apvlm.perception.marker_layout import MarkerLayout, card_size, marker_image
from apvlm.world.sim.link_meshes import simplify_far_links
from apvlm.world.sim.placement import PlacedObject, Placement
from apvlm.world.sim.robots import CameraConfig, RobotSpec
from apvlm.world.sim.textures import cloth, wood_grain

__all__ = [
    "BuiltModel",
    "build_model",
    "index_model",
    "place_objects",
    "robot_spec_file",
    "user_statistics",
    "TABLE",
    "TableTop",
    "WRIST_CAMERA",
    "FREE_CAMERA",
    "WRIST_SITE",
]

WRIST_CAMERA = "wrist_cam"
WRIST_SITE = "wrist_cam_cv"
FREE_CAMERA = "free_cam"
OBJECT_PREFIX = "obj/"


@dataclass(frozen=True)
class TableTop:
    """The simulated table top: a box whose top face is z = 0 of the base frame.

    Attributes:
        centre: (3,) box centre [m], base frame.
        half_size: (3,) half sizes [m].
        rgba: Colour.
    """

    centre: tuple[float, float, float]
    half_size: tuple[float, float, float]
    rgba: tuple[float, float, float, float]


TABLE = TableTop(
    centre=(round(0.5 * (TABLE_X[0] + TABLE_X[1]), 6), round(0.5 * (TABLE_Y[0] + TABLE_Y[1]), 6), -0.02),
    half_size=(0.5 * (TABLE_X[1] - TABLE_X[0]), 0.5 * (TABLE_Y[1] - TABLE_Y[0]), 0.02),
    rgba=(0.78, 0.70, 0.58, 1.0),
)
"""The table top the scene checks place objects on (:data:`~apvlm.core.scene_rules.TABLE_X`, ``TABLE_Y``), 4 cm thick."""

_GEOM_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
}


@dataclass(frozen=True)
class BuiltModel:
    """A compiled model and the indices the world needs.

    Attributes:
        model: The compiled model.
        object_bodies: Object name -> body id.
        robot_bodies: Body ids of the arm (including the camera housing's body).
        qpos_ids: qpos addresses of the arm joints, in :attr:`RobotSpec.joints` order.
        fixed_qpos: qpos address -> value for the joints held still.
        user_statistics: The ``model.stat`` fields the robot's MJCF sets (``<statistic>``), which
            the compiler keeps as given rather than derive from the positions.
    """

    model: mujoco.MjModel
    object_bodies: dict[str, int]
    robot_bodies: frozenset[int]
    qpos_ids: np.ndarray
    fixed_qpos: dict[int, float]
    user_statistics: frozenset[str] = frozenset()


def _flange_in_body(spec: mujoco.MjSpec, robot: RobotSpec) -> np.ndarray:
    """T_body_flange (4, 4) of the robot's flange in its flange body."""
    if robot.flange_site is None:
        return np.eye(4)
    site = spec.site(robot.flange_site)
    return make_transform(quat_to_matrix(site.quat), site.pos)


def _fix_meshdir(spec: mujoco.MjSpec, robot_mjcf: Path, robot: RobotSpec) -> None:
    """Point the spec at the robot's mesh folder when the file's own ``meshdir`` does not exist."""
    if robot.meshdir is None or (robot_mjcf.parent / spec.meshdir).is_dir():
        return
    folder = robot_mjcf.parent / robot.meshdir
    if folder.is_dir():
        spec.meshdir = str(folder)


def _set_offsets(spec: mujoco.MjSpec, robot: RobotSpec) -> None:
    """Replace the body and site positions the robot's spec overrides (the ``ur5``'s kinematics)."""
    for name, pos in robot.body_pos.items():
        body = spec.body(name)
        if body is None:
            raise ConfigError(f"robot {robot.name}: its model has no body {name!r} to move")
        body.pos = list(pos)
    for name, pos in robot.site_pos.items():
        site = spec.site(name)
        if site is None:
            raise ConfigError(f"robot {robot.name}: its model has no site {name!r} to move")
        site.pos = list(pos)


def _add_markers(spec: mujoco.MjSpec, layout: MarkerLayout) -> None:
    half = 0.5 * card_size(layout)
    for marker in layout.markers:
        name = f"aruco_{marker.id}"
        _, png = cv2.imencode(".png", marker_image(layout, marker.id))
        spec.assets[f"{name}.png"] = png.tobytes()
        spec.add_texture(name=name, type=mujoco.mjtTexture.mjTEXTURE_2D, file=f"{name}.png")
        material = spec.add_material(name=name, specular=0.0, shininess=0.0)
        material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = name
        # A plane geom maps a 2D texture once over its extent, top edge towards its +y, as ArUco's frame.
        T = marker.T_base_marker @ make_transform(np.eye(3), [0.0, 0.0, 0.0005])
        spec.worldbody.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[half, half, 0.001],
            pos=T[:3, 3],
            quat=matrix_to_quat(T[:3, :3]),
            material=name,
            contype=0,
            conaffinity=0,
        )


def _object_frame(placed: PlacedObject) -> dict[str, np.ndarray]:
    """The ``pos`` and ``quat`` of an object's body, as the spec is given them."""
    return {"pos": placed.T_base_obj[:3, 3], "quat": matrix_to_quat(placed.T_base_obj[:3, :3])}


DETAIL_GROUP = 2
"""The geom group of the drawn details of catalogue kinds (:class:`~apvlm.world.sim.objects.Detail`)."""
COLLISION_GROUP = 3
"""The geom group of the parts that collide but are not drawn (MuJoCo hides groups 3 to 5 by default)."""


def _add_texture(spec: mujoco.MjSpec, name: str, image: np.ndarray) -> None:
    """A 2D texture from an (H, W, 3) uint8 image, its row 0 at texture coordinate v = 0."""
    h, w = image.shape[:2]
    texture = spec.add_texture(name=name, type=mujoco.mjtTexture.mjTEXTURE_2D, width=w, height=h, nchannel=3)
    texture.data = np.ascontiguousarray(image).tobytes()


def _add_details(spec: mujoco.MjSpec, body: mujoco.MjsBody, placed: PlacedObject) -> None:
    """The drawn, non-colliding geoms of a catalogue kind, with their materials and meshes."""
    name = placed.spec.name
    for look in placed.shape.looks:
        material = spec.add_material(
            name=f"{name}/{look.name}",
            rgba=list(look.rgba),
            specular=look.specular,
            shininess=look.shininess,
            reflectance=0.0,
        )
        if look.texture is not None:
            _add_texture(spec, f"{name}/{look.name}", look.texture)
            material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"{name}/{look.name}"
    for k, detail in enumerate(placed.shape.details):
        common = {"name": f"{name}/d{k}", "material": f"{name}/{detail.look}", "contype": 0, "conaffinity": 0}
        if detail.mesh is not None:
            mesh = spec.add_mesh(name=f"{name}/m{k}")
            mesh.uservert = detail.mesh.vertices.ravel().tolist()
            mesh.userface = detail.mesh.faces.ravel().tolist()
            if detail.mesh.texcoords is not None:
                mesh.usertexcoord = detail.mesh.texcoords.ravel().tolist()
            mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh.name, group=DETAIL_GROUP, **common)
        else:
            size = list(detail.size) + [0.0] * (3 - len(detail.size))
            body.add_geom(
                type=_GEOM_TYPES[detail.type],
                size=size,
                pos=detail.pos,
                quat=matrix_to_quat(detail.R),
                group=DETAIL_GROUP,
                **common,
            )


def _add_objects(spec: mujoco.MjSpec, placement: Placement) -> None:
    for placed in placement.objects:
        shape = placed.shape
        body = spec.worldbody.add_body(name=OBJECT_PREFIX + placed.spec.name, **_object_frame(placed))
        rgba = placed.spec.rgba or shape.rgba
        material = spec.add_material(name=f"mat_{placed.spec.name}", specular=shape.specular, shininess=0.5)
        for k, part in enumerate(shape.parts):
            size = list(part.size) + [0.0] * (3 - len(part.size))
            body.add_geom(
                name=f"{placed.spec.name}/{k}",
                type=_GEOM_TYPES[part.type],
                size=size,
                pos=part.pos,
                quat=matrix_to_quat(part.R),
                material=material.name,
                rgba=list(part.rgba or rgba),  # a geom's own rgba overrides its material's
                **({} if part.visible else {"group": COLLISION_GROUP}),
            )
        _add_details(spec, body, placed)


TABLE_TEXTURE_M = 0.5
"""The side [m] of the table top's texture tile (wood: four planks of 12.5 cm; cloth: 64 threads)."""


def _add_environment(spec: mujoco.MjSpec, *, table: str, shadows: bool) -> None:
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    spec.visual.headlight.diffuse = [0.2, 0.2, 0.2]
    spec.visual.headlight.specular = [0.05, 0.05, 0.05]
    for light in list(spec.lights):
        spec.delete(light)
    for direction in ([0.3, 0.4, -1.0], [-0.4, -0.2, -1.0]):
        spec.worldbody.add_light(
            type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
            dir=direction,
            pos=[0.0, 0.0, 2.0],
            diffuse=[0.3, 0.3, 0.3],
            specular=[0.1, 0.1, 0.1],
            castshadow=shadows,
            bulbradius=0.08,  # a soft shadow's penumbra, as from a lamp of that size
        )
    table_material = spec.add_material(name="table", rgba=list(TABLE.rgba), specular=0.1)
    if table != "plain":
        image = wood_grain(512) if table == "wood" else cloth(256)
        _add_texture(spec, "table", image)
        table_material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "table"
        table_material.rgba = [1.0, 1.0, 1.0, 1.0]
        table_material.texuniform = True
        table_material.texrepeat = [1.0 / TABLE_TEXTURE_M, 1.0 / TABLE_TEXTURE_M]
    spec.worldbody.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=list(TABLE.half_size),
        pos=list(TABLE.centre),
        material="table",
    )
    spec.add_material(name="floor", rgba=[0.35, 0.36, 0.38, 1.0])
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3.0, 3.0, 0.1], pos=[0.0, 0.0, -0.75], material="floor"
    )


def _add_wrist_camera(spec: mujoco.MjSpec, robot: RobotSpec, camera: CameraConfig) -> None:
    if camera.mount_pos is None or camera.mount_euler_deg is None:
        raise ConfigError(
            "the wrist camera's mount is not set; fill in the robot's default with "
            "apvlm.world.sim.robots.with_mount(camera, robot)"
        )
    body = spec.body(robot.flange_body)
    T_flange_cam = make_transform(euler_xyz_to_matrix(np.deg2rad(camera.mount_euler_deg)), camera.mount_pos)
    T_body_cam = _flange_in_body(spec, robot) @ T_flange_cam
    R = T_body_cam[:3, :3]
    body.add_site(name=WRIST_SITE, pos=T_body_cam[:3, 3], quat=matrix_to_quat(R), size=[0.005, 0.005, 0.005], group=4)
    body.add_camera(
        name=WRIST_CAMERA, pos=T_body_cam[:3, 3], quat=matrix_to_quat(opencv_to_mujoco(R)), fovy=camera.fovy_deg
    )
    hx, hy, hz = camera.housing
    T_body_housing = T_body_cam @ make_transform(np.eye(3), [0.0, 0.0, -hz - 0.001])
    body.add_geom(
        name="camera_housing",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hx, hy, hz],
        pos=T_body_housing[:3, 3],
        quat=matrix_to_quat(R),
        rgba=[0.15, 0.15, 0.17, 1.0],
        mass=0.072,
    )


def robot_spec_file(robot_mjcf: Path, robot: RobotSpec) -> mujoco.MjSpec:
    """The robot's MJCF parsed (not compiled), its mesh folder and the spec's body and site
    offsets applied: what :func:`build_model` adds the scene to, and where a cached model's
    :func:`user_statistics` and asset files are read."""
    spec = mujoco.MjSpec.from_file(str(robot_mjcf))
    _fix_meshdir(spec, Path(robot_mjcf), robot)
    _set_offsets(spec, robot)
    return spec


def user_statistics(spec: mujoco.MjSpec) -> frozenset[str]:
    """The ``model.stat`` fields the robot's MJCF sets (``<statistic>``; NaN in the spec when not set)."""
    stat = spec.stat
    given = {"extent": stat.extent, "meansize": stat.meansize, "center": stat.center[0]}
    return frozenset(name for name, value in given.items() if not np.isnan(value))


def build_model(
    robot_mjcf: Path, robot: RobotSpec, placement: Placement, *, camera: CameraConfig, markers: MarkerLayout
) -> BuiltModel:
    """Compile the robot, table, markers, objects and cameras into one model.

    Args:
        robot_mjcf: The robot's MJCF file (see :func:`apvlm.world.sim.models.resolve_model`).
        robot: The robot's spec.
        placement: The posed objects of one trial.
        camera: The wrist camera, with its mount filled in (:func:`~apvlm.world.sim.robots.with_mount`).
        markers: The marker layout printed on the table.
    """
    spec = robot_spec_file(robot_mjcf, robot)
    given = user_statistics(spec)
    simplify_far_links(spec, robot_mjcf, robot)
    spec.modelname = f"apvlm_{robot.name}"
    spec.visual.global_.offwidth = max(camera.width * camera.supersample, 640)
    spec.visual.global_.offheight = max(camera.height * camera.supersample, 480)
    spec.visual.quality.shadowsize = 4096 if camera.shadows else 0
    _add_environment(spec, table=placement.table, shadows=camera.shadows)
    _add_markers(spec, markers)
    _add_objects(spec, placement)
    _add_wrist_camera(spec, robot, camera)
    spec.worldbody.add_camera(name=FREE_CAMERA, pos=[0.0, 0.0, 1.0], fovy=camera.fovy_deg)
    for body in (robot.base_body, *robot.table_bodies):
        spec.add_exclude(bodyname1="world", bodyname2=body)
    return index_model(spec.compile(), robot, placement, user_statistics=given)


def index_model(
    model: mujoco.MjModel, robot: RobotSpec, placement: Placement, *, user_statistics: frozenset[str]
) -> BuiltModel:
    """``model`` (compiled by :func:`build_model` for ``robot`` and the objects of ``placement``)
    with the indices the world needs, read from its names."""
    object_bodies = {
        p.spec.name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, OBJECT_PREFIX + p.spec.name)
        for p in placement.objects
    }
    base_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.base_body)
    robot_bodies = frozenset(b for b in range(model.nbody) if b == base_id or _is_descendant(model, b, base_id))
    qpos_ids = np.array([model.jnt_qposadr[model.joint(j).id] for j in robot.joints])
    fixed = {int(model.jnt_qposadr[model.joint(j).id]): v for j, v in robot.fixed_qpos.items()}
    return BuiltModel(model, object_bodies, robot_bodies, qpos_ids, fixed, user_statistics)


def place_objects(built: BuiltModel, placement: Placement) -> None:
    """Move the objects of ``built`` to ``placement``: the model becomes what :func:`build_model`
    compiles for ``placement``, array for array, without compiling it again.

    ``built`` must come from :func:`build_model` with the same robot, camera, markers and objects
    (the same scene, placed for any trial). The objects are static bodies, so their poses only
    set their bodies' frames (as the compiler reads the spec's ``pos`` and ``quat``, normalised),
    the constants MuJoCo derives at the initial configuration (``mj_setConst``: the cameras' and
    lights' reference positions...) and the statistics the compiler derives from where things
    are (:func:`_set_statistics`), whose extent scales the renderer's clipping planes.
    """
    model = built.model
    bodies = [built.object_bodies[placed.spec.name] for placed in placement.objects]
    frames = mujoco.MjSpec()  # the compiler's own reading of the poses (its normalisation of quat)
    for placed in placement.objects:
        frames.worldbody.add_body(**_object_frame(placed))
    compiled = frames.compile()
    model.body_pos[bodies] = compiled.body_pos[1:]
    model.body_quat[bodies] = compiled.body_quat[1:]
    data = mujoco.MjData(model)
    mujoco.mj_setConst(model, data)
    _set_statistics(model, data, keep=built.user_statistics)


def _set_statistics(model: mujoco.MjModel, data: mujoco.MjData, *, keep: frozenset[str]) -> None:
    """Set ``model.stat``'s center, extent and mean size as the compiler derives them at the
    initial configuration (MuJoCo's ``setStat``, which ``mj_setConst`` does not run), but those in
    ``keep``: the box around the bodies, joints, sites and geoms (a plane or height field counts
    a tenth of its size). Mean mass and inertia do not depend on where the static bodies are."""
    data.qpos[:] = model.qpos0
    mujoco.mj_kinematics(model, data)
    rbound = model.geom_rbound.copy()
    for g in np.flatnonzero(rbound <= 0):
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            width = max(model.geom_size[g, 0], model.geom_size[g, 1])
            rbound[g] = width * 0.1 if model.geom_size[g, 0] or model.geom_size[g, 1] else 0.01
        elif model.geom_type[g] == mujoco.mjtGeom.mjGEOM_HFIELD:
            rbound[g] = max(model.hfield_size[model.geom_dataid[g]]) * 0.1
    low = np.full(3, 1e10)
    high = np.full(3, -1e10)
    for points in (data.xpos[1:], data.xipos[1:], data.xanchor, data.site_xpos):
        if len(points):
            low, high = np.minimum(low, points.min(axis=0)), np.maximum(high, points.max(axis=0))
    low = np.minimum(low, (data.geom_xpos - rbound[:, None]).min(axis=0))
    high = np.maximum(high, (data.geom_xpos + rbound[:, None]).max(axis=0))
    meansize = _mean_body_size(model, data)  # the extent's floor even where the MJCF sets the mean size
    if "center" not in keep:
        model.stat.center[:] = (low + high) * 0.5
    if "meansize" not in keep:
        model.stat.meansize = meansize
    if "extent" not in keep:  # the table and the floor make the box more than a point
        model.stat.extent = max(max(1e-5, float(np.max(high - low))), 2 * meansize)


def _dist3(a: np.ndarray, b: np.ndarray) -> float:
    """``mju_dist3``: the distance of two points, summed in MuJoCo's order."""
    d = [float(a[i]) - float(b[i]) for i in range(3)]
    return math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])


def _mean_body_size(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """MuJoCo's mean body size: per body the largest distance from its centre of mass to a joint
    of it or of a child, or to the far side of one of its geoms (at least 1e-5), averaged over
    the bodies but the world, in MuJoCo's order of operations."""
    size = [0.0] * model.nbody
    for j in range(model.njnt):
        body = int(model.jnt_bodyid[j])
        for b in (body, int(model.body_parentid[body])):
            size[b] = max(size[b], _dist3(data.xipos[b], data.xanchor[j]))
    size[0] = 0.0
    for b in range(1, model.nbody):
        first = int(model.body_geomadr[b])
        for g in range(first, first + int(model.body_geomnum[b])):
            if model.geom_rbound[g] > 0:
                size[b] = max(size[b], float(model.geom_rbound[g]) + _dist3(data.xipos[b], data.geom_xpos[g]))
    mean = 0.0
    for b in range(1, model.nbody):
        mean += max(size[b], 1e-5) / (model.nbody - 1)
    return mean


def _is_descendant(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body > 0:
        if body == ancestor:
            return True
        body = int(model.body_parentid[body])
    return False

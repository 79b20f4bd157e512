"""The far links' visual meshes are simplified; what the camera rides on, what collides and what
weighs by its meshes is left as it is, and every simplified mesh stays where its link is."""

import dataclasses

import mujoco
import numpy as np
import pytest

from apvlm.world.sim.builder import robot_spec_file
from apvlm.world.sim.link_meshes import KEEP_FRACTION, TOLERANCE_M, simplify_far_links
from apvlm.world.sim.models import resolve_model
from apvlm.world.sim.robots import ROBOTS

pytestmark = pytest.mark.slow


def _compiled(name: str, *, simplified: bool) -> mujoco.MjModel:
    robot, mjcf = ROBOTS[name], resolve_model(name)
    spec = robot_spec_file(mjcf, robot)
    if simplified:
        simplify_far_links(spec, mjcf, robot)
    return spec.compile()


def _mesh_geoms(model: mujoco.MjModel) -> list[int]:
    return [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]


def _link_box(model: mujoco.MjModel, geom: int) -> np.ndarray:
    """The geom's mesh vertices' bounding box in its body's frame (min, max)."""
    mesh = model.geom_dataid[geom]
    v = model.mesh_vert[model.mesh_vertadr[mesh] : model.mesh_vertadr[mesh] + model.mesh_vertnum[mesh]]
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, model.geom_quat[geom])
    in_body = v @ R.reshape(3, 3).T + model.geom_pos[geom]
    return np.array([in_body.min(0), in_body.max(0)])


def _faces(model: mujoco.MjModel, geom: int) -> int:
    return int(model.mesh_facenum[model.geom_dataid[geom]])


# the share of the far links' triangles left: most of the FR3's base (its mass comes from its
# meshes) stays whole
@pytest.mark.parametrize(("name", "left"), [("panda", 0.15), ("ur5e", 0.25), ("fr3", 0.5)])
def test_far_links_are_drawn_with_fewer_triangles_and_the_rest_is_the_full_model(name, left):
    full, simple = _compiled(name, simplified=False), _compiled(name, simplified=True)
    flange = full.body(ROBOTS[name].flange_body).id
    near = {b for b in range(full.nbody) if _under(full, b, flange)}

    assert np.array_equal(full.body_mass, simple.body_mass) and np.array_equal(full.body_inertia, simple.body_inertia)
    far_before = far_after = 0
    for g in _mesh_geoms(full):
        assert np.abs(_link_box(full, g) - _link_box(simple, g)).max() <= 1.5 * TOLERANCE_M, full.geom(g).name
        collides = full.geom_contype[g] or full.geom_conaffinity[g]
        if collides or full.geom_bodyid[g] in near:
            assert _faces(simple, g) == _faces(full, g), f"{full.geom(g).name} is drawn as it is"
        else:
            far_before, far_after = far_before + _faces(full, g), far_after + _faces(simple, g)
    assert far_after < left * far_before, f"{far_after} of the far links' {far_before} triangles are left"
    assert far_after >= KEEP_FRACTION * far_before


def _under(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body > 0 and body != ancestor:
        body = int(model.body_parentid[body])
    return body == ancestor


def _two_links(tmp_path, *, scale: float):
    """An MJCF file of a far link and a flange link, each drawn with a 5120-triangle ball of 10
    cm (the far one scaled by ``scale``), each weighing by its own inertial, not by its mesh."""
    ball = mujoco.MjSpec().add_mesh()
    ball.make_sphere(subdivision=4)
    vertex = " ".join(f"{0.05 * x:.6f}" for x in ball.uservert)
    face = " ".join(str(i) for i in ball.userface)
    inertial = '<inertial pos="0 0 0" mass="1" diaginertia="0.001 0.001 0.001"/>'
    geom = '<geom type="mesh" mesh="{}" contype="0" conaffinity="0"/>'
    path = tmp_path / "two_links.xml"
    path.write_text(
        f"""<mujoco>
  <asset>
    <mesh name="far_mesh" vertex="{vertex}" face="{face}" scale="{scale} {scale} {scale}"/>
    <mesh name="near_mesh" vertex="{vertex}" face="{face}"/>
  </asset>
  <worldbody>
    <body name="far">{inertial}{geom.format("far_mesh")}
      <body name="flange" pos="0 0 0.5">{inertial}{geom.format("near_mesh")}</body>
    </body>
  </worldbody>
</mujoco>"""
    )
    return path


@pytest.mark.parametrize("scale", [1.0, 2.0])
def test_only_a_far_mesh_its_file_gives_as_it_is_is_simplified(tmp_path, scale):
    """A scaled mesh's vertices cannot be given back in its file's frame: it is drawn whole."""
    robot = dataclasses.replace(ROBOTS["panda"], flange_body="flange")
    path = _two_links(tmp_path, scale=scale)
    spec = mujoco.MjSpec.from_file(str(path))
    simplify_far_links(spec, path, robot)
    model = spec.compile()
    faces = {name: int(model.mesh(name).facenum[0]) for name in ("far_mesh", "near_mesh")}
    assert faces["near_mesh"] == 5120
    if scale == 1.0:
        assert faces["far_mesh"] <= 1.1 * KEEP_FRACTION * 5120
    else:
        assert faces["far_mesh"] == 5120

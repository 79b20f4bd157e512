"""The simulated arms and their wrist camera.

Each robot is a MuJoCo Menagerie model (the FR3 as franky-sim ships it) with an RGB-D camera like the paper's Intel RealSense
(D435 colour stream: 640 x 480, about 69 x 42 degrees) mounted on its flange, off the tool axis
and looking along it, with a housing that takes part in collision checks.

The ``ur5`` is the paper's Exp1 arm, the UR5 (CB3). No package apvlm can depend on ships a UR5
model, so the twin is the Menagerie UR5e with the UR5's kinematics: its body offsets are replaced
at load time by the UR5's published DH lengths (:data:`UR5_DH`, Universal Robots' CB3 manual,
"UR5 serie 3"). The links' meshes and collision capsules stay the UR5e's (a UR5e's links are
slightly bulkier than a UR5's), so its collision checks are a little conservative; its joint
limits are the Menagerie UR5e's.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from apvlm.core.errors import ConfigError

__all__ = ["CameraConfig", "RobotSpec", "ROBOTS", "UR5_DH", "robot_spec"]


@dataclass(frozen=True)
class CameraConfig:
    """The wrist camera (also used for the free cameras).

    Attributes:
        width, height: Image size in [px].
        fovy_deg: Vertical field of view in [deg] (42.5 is the D435 colour stream's).
        mount_pos: (3,) camera centre in the flange frame [m]; ``None`` takes the robot's default.
        mount_euler_deg: Camera orientation (OpenCV axes) in the flange frame, extrinsic xyz [deg];
            the identity looks along the flange's z axis; ``None`` takes the robot's default.
        housing: Half sizes [m] of the camera body behind the lens (x, y, z in camera axes).
        shadows: Whether the lights cast soft shadows (off: several times cheaper on llvmpipe, and
            the paper scenes' results were measured without).
        supersample: Colour images are rendered this many times larger in each direction and
            averaged down (anti-aliasing of textures and thin edges beyond the 4x multisampling
            every render has); 1 renders them at their size. Depth and segmentation stay at
            their size.
    """

    width: int = 640
    height: int = 480
    fovy_deg: float = 42.5
    mount_pos: tuple[float, float, float] | None = None
    mount_euler_deg: tuple[float, float, float] | None = None
    housing: tuple[float, float, float] = (0.045, 0.0125, 0.0125)
    shadows: bool = False
    supersample: int = 1

    def __post_init__(self) -> None:
        if self.supersample not in (1, 2, 3, 4):
            raise ConfigError(f"camera supersample {self.supersample} must be 1, 2, 3 or 4")
        if not (16 <= self.width <= 4096 and 16 <= self.height <= 4096):
            raise ConfigError(f"camera size {self.width}x{self.height} px is out of range (16..4096)")
        if not 5.0 <= self.fovy_deg <= 150.0:
            raise ConfigError(f"camera fovy_deg {self.fovy_deg} is out of range (5..150)")


@dataclass(frozen=True)
class RobotSpec:
    """What apvlm needs to know about one arm model.

    Attributes:
        name: ``panda``, ``fr3``, ``ur5e`` or ``ur5``.
        joints: The arm joints IK may move, base to tip.
        base_body: The body bolted to the table (excluded from table contacts).
        flange_body: The body the camera is fixed to.
        flange_site: A site of the model giving the flange frame in ``flange_body``; ``None`` when
            the body frame is the flange frame.
        camera_mount_pos: Default camera centre in the flange frame [m].
        camera_mount_euler_deg: Default camera orientation in the flange frame [deg].
        fixed_qpos: Joints outside ``joints`` held at these values (e.g. open fingers).
        max_joint_speed: Joint speed used to time executed paths [rad/s].
        meshdir: Mesh folder relative to the MJCF file, used when the folder the file's own
            ``<compiler meshdir>`` names does not exist (franky-sim's ``fr3.xml`` names ``assets``
            but ships its meshes in ``meshes``); ``None`` keeps the file's.
        model: The robot whose model file is loaded (:func:`apvlm.world.sim.models.resolve_model`);
            ``None``: the robot's own name (the ``ur5`` loads the ``ur5e``'s).
        body_pos: Bodies of the model file whose position in their parent [m] is replaced at load
            time (the ``ur5``'s DH lengths on the UR5e's bodies); empty keeps the file's.
        site_pos: The same for sites (the ``ur5``'s flange site).
        table_bodies: Bodies besides ``base_body`` whose contacts with the table are not checked:
            the ``ur5``'s shoulder, whose UR5e collision cylinder (around the pan axis, so it never
            moves relative to the table) reaches 1 cm below the table top at the UR5's lower d1.
    """

    name: str
    joints: tuple[str, ...]
    base_body: str
    flange_body: str
    flange_site: str | None
    camera_mount_pos: tuple[float, float, float]
    camera_mount_euler_deg: tuple[float, float, float] = (0.0, 0.0, 90.0)
    fixed_qpos: dict[str, float] = field(default_factory=dict)
    max_joint_speed: float = 0.6
    meshdir: str | None = None
    model: str | None = None
    body_pos: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    site_pos: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    table_bodies: tuple[str, ...] = ()


@dataclass(frozen=True)
class URDH:
    """The DH lengths of a Universal Robots arm (standard convention, alpha = (pi/2, 0, 0, pi/2, -pi/2, 0)).

    Attributes:
        d1, a2, a3, d4, d5, d6: The nonzero lengths [m] (a2 and a3 negative, as UR writes them).
    """

    d1: float
    a2: float
    a3: float
    d4: float
    d5: float
    d6: float


UR5_DH = URDH(d1=0.089159, a2=-0.425, a3=-0.39225, d4=0.10915, d5=0.09465, d6=0.0823)
"""The UR5 (CB3, "UR5 serie 3") DH lengths, from Universal Robots' CB3 manual."""

# The Menagerie UR5e's frames are the DH frames at the joints (its base body is the DH base frame,
# its attachment_site the DH flange): shoulder_link sits d1 up, forearm_link and wrist_1_link
# -a2 and -a3 along the upper arm and the forearm, wrist_3_link d5 on from wrist_2_link, the site
# d6 on from wrist_3_link. d4 is the sum of three offsets along the parallel joint axes
# (upper_arm_link 0.138, forearm_link -0.131, wrist_2_link): the first two are kept, so the
# shoulder and elbow meshes meet as on the UR5e, and wrist_2_link takes the rest.
_UR5E_SHOULDER_Y, _UR5E_ELBOW_Y = 0.138, -0.131
_UR5_BODY_POS: dict[str, tuple[float, float, float]] = {
    "shoulder_link": (0.0, 0.0, UR5_DH.d1),
    "forearm_link": (0.0, _UR5E_ELBOW_Y, -UR5_DH.a2),
    "wrist_1_link": (0.0, 0.0, -UR5_DH.a3),
    "wrist_2_link": (0.0, UR5_DH.d4 - _UR5E_SHOULDER_Y - _UR5E_ELBOW_Y, 0.0),
    "wrist_3_link": (0.0, 0.0, UR5_DH.d5),
}

_UR_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)


ROBOTS: dict[str, RobotSpec] = {
    "panda": RobotSpec(
        name="panda",
        joints=tuple(f"joint{i}" for i in range(1, 8)),
        base_body="link0",
        flange_body="hand",
        flange_site=None,
        # On the side of the Franka hand, 6 cm off the tool axis, its baseline across the hand and
        # the open fingers just below the bottom edge of the image.
        camera_mount_pos=(0.06, 0.0, 0.03),
        fixed_qpos={"finger_joint1": 0.04, "finger_joint2": 0.04},
    ),
    # The Franka Research 3 with the Franka Hand, as franky-sim simulates it (the Menagerie FR3
    # with the Menagerie panda's hand): the twin of a real FR3 driven through franky. Its hand
    # sits on the flange as the panda's does, so the camera mount is the panda's.
    "fr3": RobotSpec(
        name="fr3",
        joints=tuple(f"fr3_joint{i}" for i in range(1, 8)),
        base_body="fr3_link0",
        flange_body="hand",
        flange_site=None,
        camera_mount_pos=(0.06, 0.0, 0.03),
        fixed_qpos={"finger_joint1": 0.04, "finger_joint2": 0.04},
        meshdir="meshes",
    ),
    "ur5e": RobotSpec(
        name="ur5e",
        joints=_UR_JOINTS,
        base_body="base",
        flange_body="wrist_3_link",
        flange_site="attachment_site",
        camera_mount_pos=(0.06, 0.0, 0.02),
    ),
    # The paper's Exp1 arm: the UR5e's model with the UR5's kinematics (see the module docs).
    "ur5": RobotSpec(
        name="ur5",
        joints=_UR_JOINTS,
        base_body="base",
        flange_body="wrist_3_link",
        flange_site="attachment_site",
        # The lens level with the flange face, not 2 cm in front of it as on the ur5e: the paper's
        # UR5 reached the home view 0.8 m above the table, which a UR5 (its shoulder 7.4 cm lower
        # than a UR5e's) does looking down only with the camera no lower than the flange (with
        # the ur5e's mount its highest camera position there is 0.79 m, measured).
        camera_mount_pos=(0.06, 0.0, 0.0),
        model="ur5e",
        body_pos=_UR5_BODY_POS,
        site_pos={"attachment_site": (0.0, UR5_DH.d6, 0.0)},
        table_bodies=("shoulder_link",),
    ),
}


def robot_spec(name: str) -> RobotSpec:
    """The spec of a known robot; :class:`ConfigError` naming the choices otherwise."""
    try:
        return ROBOTS[name]
    except KeyError:
        raise ConfigError(f"unknown robot {name!r}; choose one of {sorted(ROBOTS)}") from None


def with_mount(camera: CameraConfig, robot: RobotSpec) -> CameraConfig:
    """``camera`` with the robot's default mount filled in."""
    return replace(
        camera,
        mount_pos=camera.mount_pos if camera.mount_pos is not None else robot.camera_mount_pos,
        mount_euler_deg=camera.mount_euler_deg if camera.mount_euler_deg is not None else robot.camera_mount_euler_deg,
    )

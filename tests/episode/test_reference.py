import dataclasses
from collections import OrderedDict
from types import SimpleNamespace

import numpy as np
import pytest

from apvlm.core.errors import ConfigError
from apvlm.core.geometry import make_transform
from apvlm.core.scene import load_scene
from apvlm.episode import reference
from apvlm.episode.actions import action_space, candidate_actions, make_grid
from apvlm.episode.reference import CANDIDATE_SPACE, REFERENCES, best_view, reference_kind, shared_references
from apvlm.perception.camera import Intrinsics, project_points
from apvlm.perception.marker_layout import default_layout
from apvlm.world.ground_truth import ObjectPose
from apvlm.world.protocol import PlanCheck, home_pose
from apvlm.world.sim.world import SimWorld


class _Truth:
    """A ground truth whose pixel counts and reachability are functions of the pose."""

    answerable_pixels = 1536

    def __init__(self, pixels, reachable, *, key="fake"):
        self.scene = SimpleNamespace(target=SimpleNamespace(name="ball"), target_group=("ball",))
        self.trial_key = key
        self._pixels, self._reachable = pixels, reachable
        self.renders = {1: 0, 8: 0}
        self.checked = []
        self.world = SimpleNamespace(
            markers=default_layout(),
            intrinsics=Intrinsics.from_fovy(width=640, height=480, fovy_deg=42.5),
            T_base_home=home_pose(),
        )
        grid = make_grid(action_space(CANDIDATE_SPACE), self.world.markers.reference.T_base_marker)
        centre = grid.vertex(2, 2, 0).position_base  # on the table, under the lattice
        self.centre = centre
        self._pose = ObjectPose("ball", None, make_transform(np.eye(3), centre), 0.02, 0.0)

    def object_pose(self, name):
        assert name == "ball"
        return self._pose

    def target_pixels_arm_at_home(self, T, *, downscale=1):
        self.renders[downscale] += 1
        return int(self._pixels(T))

    def check_camera_from_home(self, T):
        self.checked.append(T[:3, 3].copy())
        ok = self._reachable(T)
        return PlanCheck(ok, None if ok else "unreachable")


def _closeness(truth):
    """More pixels the nearer the camera is to the target (a look-down camera right above it sees most)."""
    return lambda T: 2e3 / max(np.linalg.norm(T[:3, 3] - truth.centre), 1e-3) ** 2


def test_the_best_view_is_the_reachable_candidate_showing_the_target_most():
    truth = _Truth(lambda T: 0, lambda T: True)
    truth._pixels = _closeness(truth)
    above_low = truth.centre + [0.0, 0.0, 0.1]  # the lattice's lowest level, right above the target
    view = best_view(truth.world, truth, cache=False)
    assert view is not None and np.allclose(view.T_base_cam[:3, 3], above_low)
    assert view.action == "(2; 2; 1)" and view.identifiable and view.checks == 1
    assert view.candidates == len(
        candidate_actions(
            action_space(CANDIDATE_SPACE),
            make_grid(action_space(CANDIDATE_SPACE), truth.world.markers.reference.T_base_marker),
        )
    )
    # bounded: far fewer renders than candidates, and only a few at full resolution
    assert 0 < view.coarse_renders < view.candidates / 4 and view.full_renders == 3


def test_unreachable_views_are_passed_over_in_order():
    truth = _Truth(lambda T: 0, lambda T: T[:3, 3][2] > 0.15)  # nothing below 0.15 m is reachable
    truth._pixels = _closeness(truth)
    view = best_view(truth.world, truth, cache=False)
    assert view is not None and view.T_base_cam[2, 3] == pytest.approx(0.2)
    assert all(p[2] < 0.15 for p in truth.checked[:-1]) and truth.checked[-1][2] > 0.15


def test_equal_counts_go_to_the_view_nearest_home():
    truth = _Truth(lambda T: 200, lambda T: True)  # few enough for any view of the target (the bound holds)
    view = best_view(truth.world, truth, cache=False)
    assert view is not None and view.target_pixels == 200 and not view.identifiable
    grid = make_grid(action_space(CANDIDATE_SPACE), truth.world.markers.reference.T_base_marker)
    home = truth.world.T_base_home[:3, 3]
    showing = []  # the candidates whose view contains the target's centre
    for a in candidate_actions(action_space(CANDIDATE_SPACE), grid):
        _, _, in_image = project_points(truth.centre[None], a.camera_pose(), truth.world.intrinsics)
        if in_image[0]:
            showing.append(a)
    nearest = min(
        showing,
        key=lambda a: (
            round(float(np.linalg.norm(np.asarray(a.position_base) - home)), 6),
            (a.rot_x_deg != 0) + (a.rot_y_deg != 0),
        ),
    )
    assert view.action == nearest.describe()


def test_no_view_when_no_candidate_shows_the_target_or_none_is_reachable():
    assert best_view(*(lambda t: (t.world, t))(_Truth(lambda T: 0, lambda T: True)), cache=False) is None
    truth = _Truth(lambda T: 9000, lambda T: False)
    assert best_view(truth.world, truth, cache=False) is None
    assert len(truth.checked) == 25  # reachability is checked a bounded number of times


def test_a_trial_is_derived_once_per_process_and_looked_up_after():
    truth = _Truth(lambda T: 0, lambda T: True, key="cached-trial")
    truth._pixels = _closeness(truth)
    first = best_view(truth.world, truth)
    renders = dict(truth.renders)
    again = best_view(truth.world, truth)
    assert truth.renders == renders  # no render the second time
    assert first is not None and again is not None and np.array_equal(first.T_base_cam, again.T_base_cam)
    other = _Truth(lambda T: 0, lambda T: True, key="another-trial")
    other._pixels = lambda T: 5000
    assert best_view(other.world, other) is not None and other.renders[8] > 0


def test_processes_sharing_a_folder_derive_a_trial_once(tmp_path, monkeypatch):
    def in_a_new_process(key, shows_target):
        monkeypatch.setattr(reference, "_CACHE", OrderedDict())  # nothing in the process's own cache
        truth = _Truth(lambda T: 0, lambda T: True, key=key)
        truth._pixels = _closeness(truth) if shows_target else (lambda T: 0)
        with shared_references(tmp_path / "refs"):
            return best_view(truth.world, truth), truth

    first, _ = in_a_new_process("shared-trial", True)
    again, truth = in_a_new_process("shared-trial", True)
    assert truth.renders == {1: 0, 8: 0} and truth.checked == []  # read, not derived
    assert first is not None and again is not None and np.array_equal(again.T_base_cam, first.T_base_cam)
    assert dataclasses.replace(again, T_base_cam=None, seconds=0) == dataclasses.replace(
        first, T_base_cam=None, seconds=0
    )
    assert in_a_new_process("shared-no-view", False)[0] is None
    none_again, truth = in_a_new_process("shared-no-view", False)
    assert none_again is None and truth.renders == {1: 0, 8: 0}  # "no view" is shared too


def test_a_folder_that_cannot_be_shared_through_only_stops_the_sharing(tmp_path, monkeypatch):
    monkeypatch.setattr(reference, "_CACHE", OrderedDict())
    (tmp_path / "refs").write_text("a file where the folder would be")
    truth = _Truth(lambda T: 0, lambda T: True, key="unshared-trial")
    truth._pixels = _closeness(truth)
    with shared_references(tmp_path / "refs"):
        view = best_view(truth.world, truth)
    assert view is not None and view.action == "(2; 2; 1)"


def test_every_rotating_space_can_take_every_candidate_exactly():
    # the reference's pose is one of the lattice's, so the spaces the paper reports an OE for
    # (3Dx, 3DxN, 3Dxy) can always end at its orientation and position: no irreducible OE
    assert CANDIDATE_SPACE == "3Dx"
    grid = make_grid(action_space("3Dx"), default_layout().reference.T_base_marker)
    candidates = {a.describe() for a in candidate_actions(action_space(CANDIDATE_SPACE), grid)}
    for name in ("3Dx", "3DxN", "3Dxy"):
        assert candidates <= {a.describe() for a in candidate_actions(action_space(name), grid)}, name


def test_reference_names():
    assert REFERENCES == ("best-view", "goal")
    assert reference_kind("goal") == "goal"
    with pytest.raises(ConfigError, match="reference must be one of best-view, goal, not 'home'"):
        reference_kind("home")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["tin_upright", "golfball_mug", "mug_inclined", "lego_cup_inclined", "strawberry_cup"])
def test_the_reference_of_every_packaged_scene_is_reachable_and_shows_the_target(name):
    with SimWorld(load_scene(name), "panda", seed=1) as world:
        view = best_view(world, world, cache=False)
        assert view is not None and view.identifiable
        assert world.target_pixels_arm_at_home(view.T_base_cam) >= world.answerable_pixels
        motion = world.move_camera(view.T_base_cam)  # from home, as every episode starts
        assert motion.ok, motion.reason
        assert world.target_identifiable()  # the wrist camera, arm and all, sees it from there


@pytest.mark.slow
def test_the_reference_does_not_depend_on_where_the_arm_is():
    with SimWorld(load_scene("strawberry_cup"), "panda", seed=2) as world:
        at_home = best_view(world, world, cache=False)
        far = np.array(world.T_base_home)
        far[:3, 3] = [0.3, 0.45, 0.25]  # the arm low over the table, in the views of the candidates
        assert world.move_camera(far).ok
        elsewhere = best_view(world, world, cache=False)
        assert at_home is not None and elsewhere is not None
        assert np.array_equal(at_home.T_base_cam, elsewhere.T_base_cam)
        assert at_home.target_pixels == elsewhere.target_pixels
        assert np.allclose(world.T_base_cam[:3, 3], far[:3, 3], atol=1e-3)  # and the arm stayed there

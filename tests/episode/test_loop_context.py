"""What the loop puts in front of the policy: the overlay's visited rings, the Knowledge, the images."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from apvlm.episode.actions import action_space
from apvlm.episode.loop import AgentConfig, run_episode
from apvlm.methods.ground_truth import GroundTruthBackend
from apvlm.perception.observer import EnhancedObserver
from apvlm.vlm.conversation import ImagePart, RawReply


class Scripted(GroundTruthBackend):
    """A backend that never answers and moves to the listed actions in turn, noting what it was sent.

    Args:
        truth: The world's ground truth (only to satisfy the base class; never read).
        actions: The policy's replies, in order (``{"vertex": "(1; 2)"}``, ``{"point": [...], ...}``).

    The analyzer's reasoning is ``analyzer saw view N`` (N counts its calls), so a test can
    look for what a prompt says about each view.
    """

    def __init__(self, truth, actions):
        super().__init__("oracle", truth)
        self.actions = list(actions)
        self.views = 0
        self.sent: list[tuple[str, str, int]] = []  # (schema name, prompt text, images)

    def send(self, conversation, *, schema, schema_name, params, timeout_s):
        text = "\n\n".join(turn.text for turn in conversation)
        images = sum(isinstance(p, ImagePart) for turn in conversation for p in turn.parts)
        self.sent.append((schema_name, text, images))
        if "answerable" in schema.get("properties", {}):
            reply = dict(reasoning=f"analyzer saw view {self.views}", answerable=False, answer="", confidence=0.0)
            self.views += 1
        else:
            reply = {"reasoning": "scripted", **self.actions.pop(0)}
        return RawReply(text=json.dumps(reply), tokens_in=0, tokens_out=0)


def _run(world, space, actions, **config):
    assert world.go_home().ok  # a module's worlds are shared: every episode starts at home
    backend = Scripted(world, actions)
    cfg = AgentConfig(max_iterations=len(actions), budget="moves", confidence_threshold=1.1, **config)
    episode = run_episode(world, backend.client(), cfg, space=action_space(space), query=world.scene.query, truth=world)
    return episode, backend


@pytest.mark.slow
def test_a_2da_episodes_second_overlay_rings_the_first_vertex(world_factory, monkeypatch):
    world = world_factory("tin_upright", seed=0)
    drawn = []
    observe = EnhancedObserver.observe

    def spy(self, rgb, intrinsics, T_base_cam=None, **kwargs):
        ringed = observe(self, rgb, intrinsics, T_base_cam, **kwargs)
        plain = observe(self, rgb, intrinsics, T_base_cam, **{**kwargs, "visited_vertex_ids": ()})
        drawn.append((tuple(kwargs["visited_vertex_ids"]), ringed, plain))
        return ringed

    monkeypatch.setattr(EnhancedObserver, "observe", spy)
    episode, _ = _run(world, "2DA", [{"vertex": "(2; 2)"}, {"vertex": "(1; 2)"}])
    assert [s.action.vertex for s in episode.steps if s.action] == ["(2; 2)", "(1; 2)"]
    grid = episode.grid
    first = grid.parse_label("(2; 2)").id
    assert [ids for ids, _, _ in drawn] == [(), (first,)]
    _, ringed, plain = drawn[1]
    assert ringed.projection.in_image[first]
    u, v = ringed.projection.uv[first]
    changed = np.argwhere(np.any(ringed.image != plain.image, axis=-1))  # (row, col) of the ring's pixels
    assert len(changed) > 20
    distance = np.hypot(changed[:, 1] - u, changed[:, 0] - v)
    assert distance.max() < 15  # the ring, around the vertex and nowhere else
    whitest = ringed.image[changed[:, 0], changed[:, 1]].min(axis=-1).max()
    assert whitest > 200  # drawn in white


@pytest.mark.slow
def test_3dxn_policy_never_reads_what_the_analyzer_saw_in_o_0_and_3dx_does(world_factory):
    world = world_factory("lego_cup_inclined", seed=0)
    moves = [{"point": [1, 1, 2], "rot_x_deg": 0}, {"point": [2, 1, 2], "rot_x_deg": 0}]
    for space, sees_home in (("3DxN", False), ("3Dx", True)):
        _, backend = _run(world, space, moves)
        policy = [text for name, text, _ in backend.sent if name != "AnalyzerReply"]
        assert len(policy) == 2
        assert "- step 0, at home" in policy[1]
        assert ("analyzer saw view 0" in policy[1]) is sees_home
        assert "analyzer saw view 1" in policy[1]  # the views after home are in both


@pytest.mark.slow
def test_labels_xy_draws_the_papers_overlay_and_tells_the_policy_to_count_the_level(world_factory):
    from apvlm.perception.drawing import OverlayStyle

    world = world_factory("tin_upright", seed=0)
    level_0 = OverlayStyle().level_colors[0]  # ours only: the paper's drawing has one colour
    seen = {}
    for labels in ("xyz", "xy"):
        episode, backend = _run(world, "3DD", [{"vertex": "(1; 1; 3)"}], labels=labels)
        overlay = cv2.cvtColor(cv2.imdecode(np.frombuffer(episode.steps[0].packed[1], np.uint8), 1), cv2.COLOR_BGR2RGB)
        policy = next(text for name, text, _ in backend.sent if name != "AnalyzerReply")
        seen[labels] = (
            int(np.all(overlay == level_0, axis=-1).sum()),
            "counting the grid's horizontal layers" in policy,
        )
        assert episode.config.labels == labels and episode.steps[0].action.vertex == "(1; 1; 3)"
    assert seen["xyz"][0] > 0 and not seen["xyz"][1]
    assert seen["xy"] == (0, True)


@pytest.mark.slow
def test_history_images_add_the_last_k_raw_views_after_home(world_factory):
    world = world_factory("lego_cup_inclined", seed=0)
    moves = [{"point": p, "rot_x_deg": 0} for p in ([1, 1, 2], [2, 1, 2], [2, 2, 2], [1, 2, 2], [1, 1, 3])]
    for space, home in (("3Dx", 1), ("3DxN", 0)):
        episode, backend = _run(world, space, moves, history_images=2)
        assert [s.action is not None for s in episode.steps] == [True] * 5 + [False]
        policy = [c for s in episode.steps for c in s.calls if c.prompt_name == "policy"]
        # step t: the overlay, o_0 after home (not in 3DxN), and the views of steps 1 .. t-1, at most 2
        assert [len(c.image_hashes) for c in policy] == [1, 1 + home, 2 + home, 3 + home, 3 + home]
        raw = [next(c for c in s.calls if c.prompt_name == "analyzer").image_hashes[0] for s in episode.steps]
        assert list(policy[3].image_hashes[1 + home :]) == [raw[1], raw[2]]
        assert list(policy[4].image_hashes[1 + home :]) == [raw[2], raw[3]]
        assert raw[0] not in policy[4].image_hashes[1 + home :]  # o_0 is never a history image
        texts = [text for name, text, _ in backend.sent if name != "AnalyzerReply"]
        assert texts[4].count("An earlier view without the grid, from step") == 2
        assert "from step 3 at (2; 2; 2)" in texts[4]
    none, _ = _run(world, "3Dx", moves[:2])
    assert [len(c.image_hashes) for s in none.steps for c in s.calls if c.prompt_name == "policy"] == [1, 2]


def test_agent_config_refuses_unknown_labels_and_negative_history():
    from apvlm.core.errors import ConfigError

    assert AgentConfig().labels == "xyz" and AgentConfig().history_images == 0
    with pytest.raises(ConfigError, match="labels must be 'xy' or 'xyz', not 'z'"):
        AgentConfig(labels="z")
    with pytest.raises(ConfigError, match="history_images must be at least 0, got -1"):
        AgentConfig(history_images=-1)
    with pytest.raises(ConfigError, match="whole number"):
        AgentConfig(history_images=1.5)


def _decoded(png: bytes) -> np.ndarray:
    return cv2.cvtColor(cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


@pytest.mark.slow
def test_an_episode_keeps_its_steps_images_as_png_files_from_when_no_call_shows_them_again(world_factory):
    from apvlm.vlm.image import image_sha256

    world = world_factory("lego_cup_inclined", seed=0)
    moves = [{"point": p, "rot_x_deg": 0} for p in ([1, 1, 2], [2, 1, 2], [2, 2, 2], [1, 2, 2])]
    for k in (0, 2):
        held: list[list[int]] = []  # at each step's end: which steps still hold pixels
        steps: list = []
        assert world.go_home().ok
        backend = Scripted(world, moves)
        cfg = AgentConfig(max_iterations=len(moves), confidence_threshold=1.1, history_images=k)

        def on_step(step, steps=steps, held=held):
            steps.append(step)
            held.append([s.index for s in steps if s.observation.rgb.size])

        episode = run_episode(
            world,
            backend.client(),
            cfg,
            space=action_space("3Dx"),
            query=world.scene.query,
            truth=world,
            on_step=on_step,
        )
        # while step t runs, steps t-k .. t-1 keep their pixels for its calls (home stays o_0 in the
        # loop); the earlier ones are packed once their files, encoded beside the loop, are there
        assert [set(range(max(0, t - k), t + 1)) <= set(h) for t, h in enumerate(held)] == [True] * 5
        if k == 0:  # home's files went to the encoder at step 1, three steps before the last
            assert 0 not in held[-1]
        for step in episode.steps:  # at the end, only the PNG files: pixels for pixels what was sent
            assert step.observation.rgb.size == 0 and step.packed is not None
            view, overlay = step.packed
            sent = {c.prompt_name: c.image_hashes[0] for c in step.calls}
            assert image_sha256(_decoded(view)) == sent["analyzer"]
            if step.index < len(moves):
                assert step.overlay is not None and step.overlay.size == 0
                assert image_sha256(_decoded(overlay)) == sent["policy"]
            else:
                assert step.overlay is None and overlay is None

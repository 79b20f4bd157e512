"""``apvlm bench``: median per-stage times of the simulated world, as JSON.

Stages: building a world, RGB / depth / segmentation renders at the camera's size, one IK solve
for a reachable camera pose (from the current configuration), one collision check of a
configuration, and a full checked plan (IK plus path checks). Also run by
``benchmarks/world_stages.py``.
"""

from __future__ import annotations

import json
import statistics
import time

import numpy as np

from apvlm.app.worlds import ROBOTS, make_world
from apvlm.core.geometry import look_down_rotation, make_transform
from apvlm.core.scene import load_scene


def median_ms(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(1000.0 * (time.perf_counter() - start))
    return round(statistics.median(times), 3)


def bench(robot: str, repeats: int = 30) -> dict:
    scene = load_scene("mug_inclined")
    build_ms = median_ms(lambda: make_world(scene, robot).close(), 3)
    world = make_world(scene, robot)
    rng = np.random.default_rng(0)
    targets = [
        make_transform(
            look_down_rotation(rot_x_rad=rng.uniform(-0.6, 0.6)),
            [rng.uniform(-0.25, 0.25), rng.uniform(0.2, 0.6), rng.uniform(0.25, 0.5)],
        )
        for _ in range(repeats)
    ]
    it = iter(targets * 3)
    result = {
        "robot": robot,
        "image": f"{world.intrinsics.width}x{world.intrinsics.height}",
        "build_world_ms": build_ms,
        "rgb_ms": median_ms(lambda: world.renderer.rgb(world.data), repeats),
        "depth_ms": median_ms(lambda: world.renderer.depth(world.data), repeats),
        "segmentation_ms": median_ms(lambda: world.renderer.body_ids(world.data), repeats),
        "ik_solve_ms": median_ms(lambda: world.planner.solve(next(it), q_start=world.q), repeats),
        "collision_check_ms": median_ms(lambda: world.planner.contacts(world.q), repeats),
        "plan_ms": median_ms(lambda: world.plan_camera(next(it)), repeats),
    }
    world.close()
    return result


def main() -> str:
    """Every robot's timings (:data:`apvlm.app.worlds.ROBOTS`) as a JSON text."""
    return json.dumps([bench(robot) for robot in ROBOTS], indent=2)

"""Time of one information-gain scoring of every candidate view, and of fusing one depth image.

For each scene: the home view's depth is fused into the NBV planner's voxel map, then all
candidates of the action space (3Dx: 441 grid points x rotations) are scored by ray casting,
``--repeats`` times. Prints JSON: median and worst times [ms], candidates, rays and samples.
Run: ``python benchmarks/nbv_scoring.py [--space 3Dx] [--repeats 7] [--scenes mug_inclined ...]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from apvlm.core.scene import load_scene
from apvlm.methods.nbv import NBVConfig, NextBestView
from apvlm.world.sim.world import SimWorld

SCENES = ("tin_upright", "mug_inclined", "golfball_mug", "strawberry_cup", "lego_cup_inclined")


def _ms(seconds: list[float]) -> dict[str, float]:
    return {"median_ms": round(1e3 * float(np.median(seconds)), 1), "max_ms": round(1e3 * max(seconds), 1)}


def measure(scene: str, *, space: str, repeats: int) -> dict:
    with SimWorld(load_scene(scene), "panda") as world:
        planner = NextBestView(world, world, NBVConfig(action_space=space))
        obs = world.observe(depth=True)
        t0 = time.perf_counter()
        planner.integrate(obs.depth, obs.T_base_cam)
        fuse = time.perf_counter() - t0
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            gains = planner.gains()
            times.append(time.perf_counter() - t0)
        _, t_far = planner._rays
        step = planner.map.step_fraction * planner.map.voxel_size
        return {
            "scene": scene,
            "candidates": len(planner.candidates),
            "rays_cast": int(np.count_nonzero(t_far > 0)),
            "samples": int(np.ceil(t_far[t_far > 0] / step).sum()),
            "roi_cells": planner.roi_cells,
            "best_gain": int(gains.max()),
            "score_all": _ms(times),
            "fuse_depth_ms": round(1e3 * fuse, 1),
        }


def main() -> str:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--space", default="3Dx")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--scenes", nargs="*", default=list(SCENES))
    args = parser.parse_args()
    results = [measure(s, space=args.space, repeats=args.repeats) for s in args.scenes]
    return json.dumps(
        {
            "benchmark": "nbv_scoring",
            "space": args.space,
            "cpus": os.cpu_count(),
            "machine": platform.machine(),
            "budget_ms": 200,
            "scenes": results,
        },
        indent=2,
    )


if __name__ == "__main__":
    print(main())

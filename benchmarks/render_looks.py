"""Render cost of the looks: geometric vs catalogue kinds, plain vs wood table, shadows, supersampling.

For each setting, a world is built on the Panda (the build time includes compiling the model and
making its renderers; a first world, not timed, pays the process's one-time costs) and its wrist
camera's colour image is rendered ``--repeats`` times from home and from the scene's goal view,
in ``--rounds`` rounds that take the settings in turn (a shared machine's load then falls on
all of them alike). Prints JSON: per setting the first round's build time [s], and the min and
median of its renders' wall time and the min of their CPU time (of all the process's threads,
llvmpipe's included: less disturbed by other processes on a shared machine than wall time) [ms]. The scenes are the
packaged ``golfball_mug`` (a ball in a mug, a bowl: the kinds of the paper scenes) and its twin
in catalogue kinds at the same places (``golf_ball`` in a ``coffee_mug``, a ``cereal_bowl``).
Run with ``MUJOCO_GL=egl python benchmarks/render_looks.py [--repeats 5] [--rounds 3]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from apvlm.core.scene import Scene, load_scene, scene_from_dict
from apvlm.world.sim.robots import CameraConfig
from apvlm.world.sim.world import SimWorld


def _catalogue_twin(table: str) -> Scene:
    return scene_from_dict(
        {
            "name": f"golfball_mug_catalogue_{table}",
            "query": "What is inside the mug?",
            "table": table,
            "objects": [
                {"name": "mug", "kind": "coffee_mug", "pos": [0.12, 0.48, 0.0], "euler_deg": [0.0, 0.0, 30.0]},
                {"name": "ball", "kind": "golf_ball", "inside": "mug", "target": True},
                {"name": "bowl", "kind": "cereal_bowl", "pos": [-0.2, 0.52, 0.0]},
            ],
            "goal": {"pos": [0.12, 0.48, 0.30]},
        }
    )


SETTINGS = {
    "geometric, plain (today's default)": (lambda: load_scene("golfball_mug"), CameraConfig()),
    "catalogue, plain": (lambda: _catalogue_twin("plain"), CameraConfig()),
    "catalogue, wood": (lambda: _catalogue_twin("wood"), CameraConfig()),
    "catalogue, wood, shadows": (lambda: _catalogue_twin("wood"), CameraConfig(shadows=True)),
    "catalogue, wood, supersample 2": (lambda: _catalogue_twin("wood"), CameraConfig(supersample=2)),
    "catalogue, wood, shadows + supersample 2": (
        lambda: _catalogue_twin("wood"),
        CameraConfig(shadows=True, supersample=2),
    ),
}


def measure(scene: Scene, camera: CameraConfig, *, repeats: int) -> tuple[float, dict[str, list[tuple[float, float]]]]:
    """The build time [s] of a world of ``scene``, and its renders' (wall, CPU) times [s] by view."""
    t0 = time.perf_counter()
    world = SimWorld(scene, "panda", camera=camera)
    build = time.perf_counter() - t0
    try:
        times: dict[str, list[tuple[float, float]]] = {}
        for view, T_base_cam in (("home", None), ("goal", world.placement.T_base_goal)):
            world.renderer.rgb(world.data, T_base_cam)  # the first frames compile shaders
            times[view] = []
            for _ in range(repeats):
                t0, c0 = time.perf_counter(), time.process_time()
                world.renderer.rgb(world.data, T_base_cam)
                times[view].append((time.perf_counter() - t0, time.process_time() - c0))
        return build, times
    finally:
        world.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    measure(load_scene("tin_upright"), CameraConfig(), repeats=1)
    builds: dict[str, float] = {}
    renders: dict[str, dict[str, list[tuple[float, float]]]] = {name: {"home": [], "goal": []} for name in SETTINGS}
    for _ in range(args.rounds):
        for name, (make, camera) in SETTINGS.items():
            build, times = measure(make(), camera, repeats=args.repeats)
            builds.setdefault(name, build)
            for view, seconds in times.items():
                renders[name][view] += seconds
    results = {
        name: {
            "build_s": round(builds[name], 3),
            **{
                view: {
                    "min_ms": round(1e3 * min(w for w, _ in s), 1),
                    "median_ms": round(1e3 * float(np.median([w for w, _ in s])), 1),
                    "cpu_min_ms": round(1e3 * min(c for _, c in s), 1),
                }
                for view, s in renders[name].items()
            },
        }
        for name in SETTINGS
    }
    machine = {"gl": os.environ.get("MUJOCO_GL", ""), "cpus": os.cpu_count(), "python": platform.python_version()}
    print(
        json.dumps({"machine": machine, "repeats": args.repeats, "rounds": args.rounds, "settings": results}, indent=2)
    )


if __name__ == "__main__":
    main()

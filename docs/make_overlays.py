"""Render the Enhanced Observation of each paper scene at the Panda's home view into docs/.

Run by hand from the repository root: ``python docs/make_overlays.py``. Writes
``docs/overlay_<scene>.png`` (3D grid, labelled) for every packaged scene, and
``docs/overlay_<scene>_2d.png`` for the first one (the 2DA grid).
"""

from __future__ import annotations

from pathlib import Path

import cv2

from apvlm.app.worlds import make_world
from apvlm.core.scene import load_scene, packaged_scenes
from apvlm.perception.grid import grid_spec
from apvlm.perception.observer import EnhancedObserver

OUT = Path(__file__).resolve().parent


def main() -> None:
    for k, name in enumerate(sorted(packaged_scenes())):
        with make_world(load_scene(name), "panda", seed=None) as world:
            obs = world.observe(depth=False)
            kinds = ("3D", "2D") if k == 0 else ("3D",)
            for kind in kinds:
                observer = EnhancedObserver(world.markers, grid_spec(kind))
                eo = observer.observe(obs.rgb, obs.intrinsics, obs.T_base_cam)
                suffix = "" if kind == "3D" else "_2d"
                path = OUT / f"overlay_{name}{suffix}.png"
                cv2.imwrite(str(path), cv2.cvtColor(eo.image, cv2.COLOR_RGB2BGR))
                print(f"{path.relative_to(OUT.parent)}: {eo.source} ({eo.note})")


if __name__ == "__main__":
    main()

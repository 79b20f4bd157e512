"""`apvlm overlay`: the grid on a user's photograph, intrinsics files, and the errors it names."""

from __future__ import annotations

import argparse
import json

import cv2
import numpy as np
import pytest

from apvlm.cli.errors import IntrinsicsError, NoMarkerError
from apvlm.cli.overlay import add_overlay_parser, load_intrinsics, overlay_command
from apvlm.core.scene import packaged_scenes
from apvlm.perception.grid import grid_spec
from apvlm.perception.observer import EnhancedObserver


@pytest.fixture(scope="module")
def world(world_factory):
    return world_factory(sorted(packaged_scenes())[0])


def _write_inputs(tmp_path, world):
    obs = world.observe(depth=False)
    image = tmp_path / "photo.png"
    cv2.imwrite(str(image), cv2.cvtColor(obs.rgb, cv2.COLOR_RGB2BGR))
    yaml = tmp_path / "camera.yaml"
    fs = cv2.FileStorage(str(yaml), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", obs.intrinsics.width)
    fs.write("image_height", obs.intrinsics.height)
    fs.write("camera_matrix", obs.intrinsics.K)
    fs.write("distortion_coefficients", np.zeros((1, 5)))
    fs.release()
    layout = tmp_path / "table.toml"
    layout.write_text(
        'dictionary = "DICT_4X4_50"\nsize = 0.05\nreference_id = 0\n'
        + "".join(f"[[markers]]\nid = {m.id}\npos = {m.position.tolist()}\n" for m in world.markers.markers)
    )
    return obs, image, yaml, layout


def _parse(argv):
    parser = argparse.ArgumentParser(prog="apvlm")
    add_overlay_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(argv)


@pytest.mark.slow
def test_overlay_command_on_a_rendered_photo(tmp_path, world, capsys) -> None:
    obs, image, yaml, layout = _write_inputs(tmp_path, world)
    out = tmp_path / "out" / "overlay.png"
    args = _parse(["overlay", str(image), "--intrinsics", str(yaml), "--markers", str(layout), "--out", str(out)])
    assert args.func is overlay_command
    assert overlay_command(args) == 0
    written = cv2.imread(str(out))
    assert written.shape == obs.rgb.shape and (written != cv2.imread(str(image))).any()
    assert "markers [0, 3, 4]" in capsys.readouterr().out
    # The same grid as the library draws with the simulator's own intrinsics.
    expected = EnhancedObserver(world.markers, grid_spec("3D")).observe(obs.rgb, obs.intrinsics, None).image
    assert np.abs(written[..., ::-1].astype(int) - expected.astype(int)).max() <= 1
    out2 = tmp_path / "plain.png"
    args = _parse(
        [
            "overlay",
            str(image),
            "--intrinsics",
            str(yaml),
            "--markers",
            str(layout),
            "--grid",
            "2D",
            "--no-labels",
            "--out",
            str(out2),
        ]
    )
    assert overlay_command(args) == 0 and out2.is_file()


@pytest.mark.slow
def test_overlay_command_errors(tmp_path, world) -> None:
    _obs, image, yaml, layout = _write_inputs(tmp_path, world)
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640, 3), 200, np.uint8))
    args = _parse(
        ["overlay", str(blank), "--intrinsics", str(yaml), "--markers", str(layout), "--out", str(tmp_path / "o.png")]
    )
    with pytest.raises(NoMarkerError, match="no marker"):
        overlay_command(args)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"fx": 600, "fy": 600, "cx": 320}))
    args = _parse(
        ["overlay", str(image), "--intrinsics", str(bad), "--markers", str(layout), "--out", str(tmp_path / "o.png")]
    )
    with pytest.raises(IntrinsicsError, match=r"bad\.json: field 'camera_matrix'"):
        overlay_command(args)


def test_load_intrinsics_forms(tmp_path) -> None:
    K = [[600.0, 0.0, 320.0], [0.0, 610.0, 240.0], [0.0, 0.0, 1.0]]
    forms = {
        "a.json": {
            "camera_matrix": K,
            "distortion_coefficients": [0.1, 0, 0, 0, 0],
            "image_width": 640,
            "image_height": 480,
        },
        "b.json": {
            "camera_matrix": {"rows": 3, "cols": 3, "data": [v for row in K for v in row]},
            "image_width": 640,
            "image_height": 480,
        },
        "c.json": {"fx": 600, "fy": 610, "cx": 320, "cy": 240, "width": 640, "height": 480},
    }
    for name, doc in forms.items():
        (tmp_path / name).write_text(json.dumps(doc))
        intr = load_intrinsics(tmp_path / name)
        assert (intr.fx, intr.fy, intr.cx, intr.cy, intr.width, intr.height) == (600, 610, 320, 240, 640, 480)
    assert load_intrinsics(tmp_path / "a.json").dist[0] == pytest.approx(0.1)
    ros = tmp_path / "ros.yaml"  # ROS camera_info style: plain maps, no !!opencv-matrix tag
    ros.write_text(
        "image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
        "  data: [600, 0, 320, 0, 610, 240, 0, 0, 1]\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n"
        "  data: [0.1, 0, 0, 0, 0]\n"
    )
    intr = load_intrinsics(ros)
    assert (intr.fx, intr.fy, intr.width, intr.dist[0]) == (600, 610, 640, pytest.approx(0.1))
    with pytest.raises(IntrinsicsError, match="image_width"):
        load_intrinsics(tmp_path / "a.json", image_size=(1280, 720))
    with pytest.raises(IntrinsicsError, match="not found"):
        load_intrinsics(tmp_path / "missing.yaml")
    (tmp_path / "k.json").write_text(json.dumps({"camera_matrix": [1, 2, 3], "image_width": 1, "image_height": 1}))
    with pytest.raises(IntrinsicsError, match="'camera_matrix': expected 3x3"):
        load_intrinsics(tmp_path / "k.json")

"""`apvlm overlay`: the grid on a user's photograph and the errors it names (intrinsics files: tests/perception)."""

from __future__ import annotations

import argparse
import json

import cv2
import numpy as np
import pytest

from apvlm.cli.errors import NoMarkerError
from apvlm.cli.overlay import add_overlay_arguments, overlay_command
from apvlm.core.errors import ConfigError
from apvlm.core.scene import packaged_scenes
from apvlm.perception.errors import IntrinsicsFileError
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
    add_overlay_arguments(parser.add_subparsers(dest="command").add_parser("overlay"))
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
    with pytest.raises(IntrinsicsFileError, match=r"bad\.json: field 'camera_matrix'"):
        overlay_command(args)


def _overlay_args(image, intrinsics, layout, out, *flags):
    return _parse(
        ["overlay", str(image), "--intrinsics", str(intrinsics), "--markers", str(layout), "--out", str(out), *flags]
    )


@pytest.mark.slow
def test_a_photo_turned_by_its_exif_orientation_is_named_and_can_be_read_as_stored(tmp_path, world) -> None:
    from PIL import Image

    obs, _image, yaml, layout = _write_inputs(tmp_path, world)
    # A phone's portrait JPEG: the sensor's 640x480 pixels, tagged "rotate 90 degrees clockwise to show".
    exif = Image.Exif()
    exif[0x0112] = 6
    photo = tmp_path / "phone.jpg"
    Image.fromarray(obs.rgb).save(photo, exif=exif.tobytes(), quality=95)
    out = tmp_path / "overlay.png"
    with pytest.raises(IntrinsicsFileError) as info:
        overlay_command(_overlay_args(photo, yaml, layout, out))
    message = str(info.value)
    assert message == (
        f"{photo} is 480x640 px as its EXIF orientation turns it, but {yaml} is for the 640x480 px it stores: "
        "pass --ignore-orientation to use the pixels as stored"
    )
    assert not out.exists()
    assert overlay_command(_overlay_args(photo, yaml, layout, out, "--ignore-orientation")) == 0
    assert cv2.imread(str(out)).shape == (480, 640, 3)


@pytest.mark.slow
def test_a_truncated_jpeg_is_refused_not_drawn_on_with_a_grey_part(tmp_path, world) -> None:
    obs, _image, yaml, layout = _write_inputs(tmp_path, world)
    ok, data = cv2.imencode(".jpg", cv2.cvtColor(obs.rgb, cv2.COLOR_RGB2BGR))
    assert ok
    photo = tmp_path / "cut.jpg"
    photo.write_bytes(data.tobytes()[: len(data) * 2 // 3])  # a copy that stopped a third short
    out = tmp_path / "overlay.png"
    with pytest.raises(
        ConfigError, match=r"cut\.jpg: the JPEG is truncated \(it ends before its end-of-image marker\)"
    ):
        overlay_command(_overlay_args(photo, yaml, layout, out))
    assert not out.exists()


@pytest.mark.slow
def test_a_poor_marker_fit_is_written_with_a_warning(tmp_path, world, capsys) -> None:
    obs, _image, _yaml, layout = _write_inputs(tmp_path, world)
    scale = 4  # markers of ~150 px, so a wrong lens model shows as pixels of corner error
    big = cv2.resize(cv2.cvtColor(obs.rgb, cv2.COLOR_RGB2BGR), None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)
    photo = tmp_path / "big.png"
    cv2.imwrite(str(photo), big)
    K = obs.intrinsics
    camera = {
        "fx": K.fx * scale,
        "fy": K.fy * scale,
        "cx": (K.cx + 0.5) * scale - 0.5,
        "cy": (K.cy + 0.5) * scale - 0.5,
    }
    right, wrong = tmp_path / "right.json", tmp_path / "wrong.json"
    right.write_text(json.dumps(camera | {"dist": [0, 0, 0, 0, 0]}))
    wrong.write_text(json.dumps(camera | {"dist": [0.3, 0, 0, 0, 0]}))  # another lens's distortion

    assert overlay_command(_overlay_args(photo, right, layout, tmp_path / "right.png")) == 0
    assert capsys.readouterr().err == ""
    assert overlay_command(_overlay_args(photo, wrong, layout, tmp_path / "wrong.png")) == 0
    printed = capsys.readouterr()
    assert printed.out.startswith(f"wrote {tmp_path / 'wrong.png'}: ")
    (warning,) = printed.err.splitlines()
    assert warning.startswith("apvlm: warning: the marker fit is poor: ")
    assert "px rms, above 2.0 px (the larger of 2 px and 1% of the markers' side), so the grid may be off" in warning

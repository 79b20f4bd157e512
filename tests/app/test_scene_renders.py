"""``apvlm scenes --render`` says "images written" only when every image was written; with
``--set``, a benchmark set's contact sheets tile each scene's home and best view."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from apvlm.app.scene_renders import SHEET_COLUMNS
from apvlm.cli.main import main
from apvlm.core.scene import packaged_scenes
from bench_set_files import scene_text, write_set

SCENES = {"easy-01": "tin_upright", "easy-02": "golfball_mug"}


@pytest.mark.slow
def test_a_render_that_cannot_be_written_is_one_line_and_never_said_written(tmp_path, capsys):
    out = tmp_path / "renders"
    first = next(iter(packaged_scenes()))
    (out / f"{first}_home.png").mkdir(parents=True)  # its place is taken: cv2.imwrite would return False
    assert main(["scenes", "--render", str(out)]) == 2
    captured = capsys.readouterr()
    assert "images written" not in captured.out
    assert captured.err == f"apvlm: error: Is a directory: {out / f'{first}_home.png'}\n"


@pytest.mark.slow
def test_a_sets_contact_sheet_tiles_each_scenes_home_and_best_view_per_tier(bench_root, tmp_path, capsys):
    fields = 'tier = "easy"\n'
    write_set(bench_root, {s: scene_text(p, name=s, fields=fields) for s, p in SCENES.items()})
    out = tmp_path / "sheets"
    assert main(["scenes", "--render", str(out), "--set", "apvlm-bench-v1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[:2] for line in lines[:2]] == [
        ["apvlm-bench-v1/easy-01", "easy"],
        ["apvlm-bench-v1/easy-02", "easy"],
    ]
    assert lines[2] == f"easy: 2 scenes on {out / 'apvlm-bench-v1_easy.jpg'}"
    assert [p.name for p in out.iterdir()] == ["apvlm-bench-v1_easy.jpg"]  # one sheet per tier, nothing else
    sheet = cv2.imread(str(out / "apvlm-bench-v1_easy.jpg"))
    tile_w, caption = 640, sheet.shape[0] - 240  # home and best view at half size, side by side, under a caption
    assert sheet.shape[1:] == (SHEET_COLUMNS * tile_w, 3) and 40 < caption < 80  # the row padded to its columns
    for i, scene in enumerate(SCENES):
        tile = sheet[:, i * tile_w : (i + 1) * tile_w]
        home, best = tile[caption:, :320].astype(int), tile[caption:, 320:].astype(int)
        assert home.mean() > 40 and best.mean() > 40, scene  # both rendered (the arm reached the best view)
        assert np.abs(home - best).mean() > 20, scene  # from another pose
        assert "identifiable from" in lines[i] and "best view NOT reached" not in lines[i]
    assert sheet[:, 2 * tile_w + 16 :].max() <= 8  # the padding is black (JPEG rings a little at its edge)

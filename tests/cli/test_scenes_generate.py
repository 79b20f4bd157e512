"""``apvlm scenes --generate``: what it needs, what it prints, and the files it leaves."""

from __future__ import annotations

import pytest

from apvlm.cli.main import main
from apvlm.core.scene import load_scene


def test_generate_needs_a_tier_and_a_folder(tmp_path, capsys):
    assert main(["scenes", "--generate", "2", "--out", str(tmp_path)]) == 2
    assert "--generate N needs --tier easy|medium|hard and --out DIR" in capsys.readouterr().err
    assert main(["scenes", "--generate", "2", "--tier", "easy"]) == 2
    with pytest.raises(SystemExit):
        main(["scenes", "--generate", "0", "--tier", "easy", "--out", str(tmp_path)])
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_generate_writes_checked_scenes_and_says_what_it_rejected(tmp_path, capsys):
    out = tmp_path / "set"
    assert main(["scenes", "--generate", "1", "--seed", "2", "--tier", "easy", "--out", str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert f"apvlm scenes: wrote 1 easy scene(s) (seed 2) into {out}" in printed
    assert "apvlm scenes: rejected " in printed and f"{out / 'MANIFEST.sha256'}" in printed
    assert load_scene(out / "easy-01.toml").tier == "easy"
    assert main(["scenes", "--generate", "1", "--seed", "2", "--tier", "easy", "--out", str(out)]) == 2
    assert "already holds easy-01.toml; give --overwrite" in capsys.readouterr().err


def test_the_rejections_are_printed_one_reason_a_line_most_first(tmp_path, capsys, monkeypatch):
    from apvlm.app import scene_generator

    made = scene_generator.Generation(
        (tmp_path / "hard-01.toml",),
        {"visible from home on ur5e": 1, "no reachable view shows it on panda": 7},
        tmp_path / "MANIFEST.sha256",
    )
    monkeypatch.setattr(scene_generator, "generate_scenes", lambda *a, **k: made)
    assert main(["scenes", "--generate", "1", "--tier", "hard", "--out", str(tmp_path), "--no-progress"]) == 0
    lines = capsys.readouterr().out.splitlines()
    start = lines.index("apvlm scenes: rejected 8 candidate(s):")
    assert lines[start + 1 : start + 3] == ["  7 no reachable view shows it on panda", "  1 visible from home on ur5e"]

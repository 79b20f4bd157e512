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

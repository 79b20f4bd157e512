"""Benchmark sets: scenes named ``SET/SCENE`` resolve to their set's files, and a file whose digest
differs from the set's manifest is refused in one line naming it."""

from __future__ import annotations

import pytest

from apvlm.app.jobs import scene_digest
from apvlm.core.bench_sets import MANIFEST, bench_scene_file, bench_sets, set_scenes, write_manifest
from apvlm.core.errors import SceneError
from apvlm.core.scene import load_scene
from bench_set_files import scene_text, write_set

SCENES = {
    "easy-01": scene_text("tin_upright", name="easy-01"),
    "hard-01": scene_text("mug_inclined", name="hard-01"),
}


def test_a_sets_scenes_are_named_by_set_and_stem_in_the_manifests_order(tmp_path):
    folder = write_set(tmp_path, SCENES)
    (tmp_path / "notes").mkdir()  # no manifest: not a set
    assert bench_sets(tmp_path) == {"apvlm-bench-v1": folder}
    assert set_scenes("apvlm-bench-v1", root=tmp_path) == {
        "apvlm-bench-v1/easy-01": folder / "easy-01.toml",
        "apvlm-bench-v1/hard-01": folder / "hard-01.toml",
    }
    assert bench_scene_file("apvlm-bench-v1/hard-01", root=tmp_path) == folder / "hard-01.toml"
    for other in ("hard-01", "apvlm-bench-v1", "other-set/easy-01", "apvlm-bench-v1/easy-01.toml", "a/b/c"):
        assert bench_scene_file(other, root=tmp_path) is None, other
    listed = r"\(its scenes: easy-01 \.\.\. hard-01, 2 scenes\)$"
    with pytest.raises(SceneError, match=r"^benchmark set apvlm-bench-v1 has no scene 'easy-02' " + listed):
        bench_scene_file("apvlm-bench-v1/easy-02", root=tmp_path)
    with pytest.raises(SceneError, match=r"^no benchmark set 'v2'; the sets are \['apvlm-bench-v1'\]$"):
        set_scenes("v2", root=tmp_path)


def test_an_edited_file_is_refused_in_one_line_naming_it(tmp_path):
    folder = write_set(tmp_path, SCENES)
    edited = folder / "hard-01.toml"
    edited.write_text(edited.read_text().replace("What is inside the mug?", "What is inside the cup?"))
    for refuse in (
        lambda: bench_scene_file("apvlm-bench-v1/hard-01", root=tmp_path),
        lambda: set_scenes("apvlm-bench-v1", root=tmp_path),
    ):
        with pytest.raises(SceneError) as error:
            refuse()
        message = str(error.value)
        assert "\n" not in message
        assert message.startswith(f"benchmark set apvlm-bench-v1: hard-01.toml differs from its digest in {MANIFEST}")
    assert bench_scene_file("apvlm-bench-v1/easy-01", root=tmp_path) == folder / "easy-01.toml"  # the others still load
    write_manifest(folder)  # the set regenerated with its manifest
    assert bench_scene_file("apvlm-bench-v1/hard-01", root=tmp_path) == edited


def test_missing_unlisted_files_and_bad_manifest_lines_are_refused(tmp_path):
    folder = write_set(tmp_path, SCENES)
    (folder / "extra-01.toml").write_text(SCENES["easy-01"])
    with pytest.raises(SceneError, match=f"^benchmark set apvlm-bench-v1: extra-01.toml is not in {MANIFEST} "):
        set_scenes("apvlm-bench-v1", root=tmp_path)
    (folder / "extra-01.toml").unlink()
    (folder / "easy-01.toml").unlink()
    with pytest.raises(
        SceneError, match=f"^benchmark set apvlm-bench-v1: easy-01.toml is in {MANIFEST} but cannot be read"
    ):
        set_scenes("apvlm-bench-v1", root=tmp_path)
    (folder / MANIFEST).write_text("0123  easy-01.toml\n")
    with pytest.raises(SceneError, match=f"^benchmark set apvlm-bench-v1: {MANIFEST} line 1 is not "):
        bench_scene_file("apvlm-bench-v1/easy-01", root=tmp_path)


def test_load_scene_and_the_job_keys_digest_resolve_the_packaged_sets_names(bench_root):
    folder = write_set(bench_root, SCENES)
    scene = load_scene("apvlm-bench-v1/easy-01")
    assert scene.name == "easy-01" and scene.query == "What is inside the tin?"
    assert scene_digest("apvlm-bench-v1/easy-01") == scene_digest(str(folder / "easy-01.toml")) != "missing"
    (folder / "easy-01.toml").write_text(SCENES["easy-01"] + "\n# edited\n")
    scene_digest.cache_clear()
    for refuse in (load_scene, scene_digest):
        with pytest.raises(SceneError, match="easy-01.toml differs from its digest"):
            refuse("apvlm-bench-v1/easy-01")
    with pytest.raises(SceneError, match=r"a benchmark scene \(SET/SCENE\) nor an existing file"):
        load_scene("apvlm-bench-v2/easy-01")

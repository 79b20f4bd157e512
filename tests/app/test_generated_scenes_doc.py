"""docs/generated-scenes.md's table of the tiers says what TIER_KNOBS holds."""

from __future__ import annotations

from pathlib import Path

from apvlm.app.scene_sampler import TIER_KNOBS

DOC = Path(__file__).resolve().parents[2] / "docs" / "generated-scenes.md"


def _row(label: str) -> list[str]:
    for line in DOC.read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[0].startswith(label):
            return cells[1:]
    raise AssertionError(f"no row {label!r}")


def _span(lo: float, hi: float) -> str:
    return f"{lo:g}" if lo == hi else f"{lo:g} to {hi:g}"


def test_the_tier_table_gives_the_knobs():
    knobs = list(TIER_KNOBS.values())
    assert _row("holder's tilt") == [_span(*k.tilt_deg) for k in knobs]
    assert _row("its distance") == [_span(*k.distance_m) for k in knobs]
    assert _row("clutter") == [_span(*k.clutter) for k in knobs]
    assert _row("a which query's other containers") == [_span(*k.others) for k in knobs]
    shares = ["less than the threshold" if k.home_share == 1 else f"less than {k.home_share:g} of it" for k in knobs]
    assert _row("what the home view may show") == shares
    occluders = _row("an occluder")
    for cell, k in zip(occluders, knobs, strict=True):
        assert (cell == "never") == (k.occluder == 0)
        if k.occluder:
            assert f"{k.occluder_height_m[0]:g} to {k.occluder_height_m[1]:g} m high" in cell

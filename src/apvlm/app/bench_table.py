"""The benchmark's table in ``apvlm report``: per tier, robot and method, the VLM's success rate
beside the ceiling and the floor.

Episodes of scenes that have a ``tier`` (the generated ones, :mod:`apvlm.core.bench_sets`'s
sets) are grouped by (VLM, mode, agent settings, tier, robot, method), and once more over all
tiers (tier ``all``). Each row gives:

- **SR** of the VLM: successes / episodes with a Wilson 95 % interval (:mod:`apvlm.core.stats`);
- **oracle SR**, **random SR**: the success rates of the ground-truth policies ``oracle`` (the
  ceiling) and ``random`` (the floor) on the same tier, robot and method (``apvlm eval
  --protocol bench`` runs their jobs beside the VLM's); – where they did not run;
- **difficulty**: the mean, over the row's scenes, of the scene file's ``difficulty`` for the
  robot: the moves the oracle needed with 3Dx when the generator checked the scene; – where
  no scene gives one.

A row is made for each VLM that is not one of the bounds, or, when only they ran, for the
oracle. The tier and the difficulty are read from the scene files the episodes' jobs name
(``SET/SCENE`` names resolve to the packaged sets); a scene that no longer loads is left out
of the table, and the table says so.
"""

from __future__ import annotations

import csv
import io
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

from apvlm.core.errors import SceneError
from apvlm.core.files import write_atomic
from apvlm.core.scene import TIERS, Scene, load_scene
from apvlm.core.stats import wilson_interval
from apvlm.records.results import ResultsLine

__all__ = ["BOUNDS", "ALL_TIERS", "bench_rows", "bench_markdown", "write_bench_csv", "bench_plots"]

BOUNDS = ("oracle", "random")
"""The ground-truth policies set beside the VLM: the ceiling and the floor."""

ALL_TIERS = "all"
"""The tier of the rows over every tier."""

_TIER_ORDER = (*TIERS, ALL_TIERS)


def _tiered_scenes(lines: list[ResultsLine]) -> tuple[dict[str, Scene], list[str]]:
    """The scenes the lines' jobs name that have a tier (by job scene name), and one problem
    line per scene that does not load."""
    scenes: dict[str, Scene] = {}
    problems = []
    for name in sorted({str(line.job.get("scene")) for line in lines if line.job.get("scene")}):
        try:
            scene = load_scene(name)
        except SceneError as error:
            problems.append(str(error))
            continue
        if scene.tier is not None:
            scenes[name] = scene
    return scenes, problems


def _rate(lines: list[ResultsLine]) -> tuple[int, int]:
    return sum(1 for r in lines if r.success), len(lines)


def bench_rows(
    lines: list[ResultsLine], *, method_rank: Callable[[str], tuple[int, str]]
) -> tuple[list[dict[str, Any]], list[str]]:
    """The benchmark table's rows (see the module docs), and one line per scene left out because
    it does not load. No rows when no episode's scene has a tier.

    Args:
        lines: The results lines.
        method_rank: Sort key of a method name (the report's method order).

    Returns:
        The rows, ordered by VLM, mode, agent settings, tier (easy, medium, hard, all), robot
        and method; each with ``vlm mode agent tier robot method scenes n successes sr sr_lo
        sr_hi oracle_n oracle_sr random_n random_sr difficulty``.
    """
    scenes, problems = _tiered_scenes(lines)
    cells: dict[tuple[str, ...], list[ResultsLine]] = defaultdict(list)
    for line in lines:
        scene = scenes.get(str(line.job.get("scene")))
        if scene is None:
            continue
        for tier in (str(scene.tier), ALL_TIERS):
            cells[(str(line.vlm), line.mode, line.agent_text, tier, str(line.robot), line.method)].append(line)
    vlms = {key[0] for key in cells}
    specs = sorted(v for v in vlms if v not in BOUNDS) or [b for b in BOUNDS if b in vlms][:1]
    rows = []
    for key, members in cells.items():
        vlm, mode, settings, tier, robot, method = key
        if vlm not in specs:
            continue
        successes, n = _rate(members)
        lo, hi = wilson_interval(successes, n)
        row: dict[str, Any] = {
            "vlm": vlm,
            "mode": mode,
            "agent": settings,
            "tier": tier,
            "robot": robot,
            "method": method,
            "scenes": len({str(r.job["scene"]) for r in members}),
            "n": n,
            "successes": successes,
            "sr": successes / n,
            "sr_lo": lo,
            "sr_hi": hi,
        }
        for bound in BOUNDS:
            bound_lines = cells.get((bound, *key[1:]), [])
            wins, count = _rate(bound_lines)
            row[f"{bound}_n"] = count
            row[f"{bound}_sr"] = wins / count if count else None
        moves = [
            scenes[name].difficulty[robot]
            for name in sorted({str(r.job["scene"]) for r in members})
            if robot in scenes[name].difficulty
        ]
        row["difficulty"] = sum(moves) / len(moves) if moves else None
        rows.append(row)
    rows.sort(
        key=lambda r: (
            r["vlm"],
            r["mode"],
            r["agent"],
            _TIER_ORDER.index(r["tier"]),
            r["robot"],
            method_rank(r["method"]),
        )
    )
    return rows, problems


def _sets(lines: list[ResultsLine]) -> list[str]:
    """The benchmark sets the lines' scenes come from (``SET`` of ``SET/SCENE`` names)."""
    names = {str(line.job.get("scene", "")) for line in lines}
    return sorted({n.partition("/")[0] for n in names if "/" in n and not n.endswith(".toml")})


def _groups(rows: list[dict[str, Any]]) -> dict[tuple[str, str, str], list[dict[str, Any]]]:
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(r["vlm"], r["mode"], r["agent"])].append(r)
    return groups


def _sr(value: float | None) -> str:
    return "–" if value is None else f"{value:.2f}"


def bench_markdown(rows: list[dict[str, Any]], problems: list[str], *, lines: list[ResultsLine]) -> str:
    """The benchmark section of ``summary.md`` ('' without rows)."""
    if not rows:
        return ""
    sets = _sets(lines)
    out = [
        "## Benchmark: per tier, beside the ceiling and the floor\n",
        (f"Scenes of {', '.join(f'`{s}`' for s in sets)}. " if sets else "")
        + "SR of the VLM with its Wilson 95 % interval; beside it the success rates of the ground-truth "
        "`oracle` (the ceiling: it reads the simulator) and `random` (the floor: random reachable moves, the "
        "oracle's verdicts) on the same tier, robot and method; difficulty: the mean over the row's scenes of the moves "
        "the oracle needed with 3Dx on that robot when the generator checked the scene (the scene file's "
        "`difficulty`). Tier `all` is every tier together.\n",
    ]
    if problems:
        out.append(
            f"- **Left out**: {len(problems)} scene(s) named by these results no longer load, so their episodes "
            f"are in no row (first: {problems[0]}).\n"
        )
    for (vlm, mode, settings), group in _groups(rows).items():
        out.append(f"### VLM `{vlm}`, {mode}" + (f", {settings}" if settings else "") + "\n")
        out.append(
            "| tier | robot | method | scenes | n | SR [95% CI] | oracle SR | random SR | difficulty (oracle moves) |"
        )
        out.append("|---|---|---|---|---|---|---|---|---|")
        for r in group:
            tier = f"**{r['tier']}**" if r["tier"] == ALL_TIERS else r["tier"]
            difficulty = "–" if r["difficulty"] is None else f"{r['difficulty']:.2f}"
            out.append(
                f"| {tier} | {r['robot']} | {r['method']} | {r['scenes']} | {r['n']} "
                f"| {r['sr']:.2f} [{r['sr_lo']:.2f}, {r['sr_hi']:.2f}] "
                f"| {_sr(r['oracle_sr'])} | {_sr(r['random_sr'])} | {difficulty} |"
            )
        out.append("")
    return "\n".join(out) + "\n"


def write_bench_csv(rows: list[dict[str, Any]], path: Path) -> None:
    """The rows as CSV (one column per row field)."""
    table = io.StringIO()
    writer = csv.DictWriter(table, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    write_atomic(path, table.getvalue())


def bench_plots(rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """One figure per (VLM, mode, agent settings): per robot, the SR by tier of each method, with
    its interval, and the oracle's (green) and the random policy's (red) SR as marks; returns the files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for (vlm, mode, settings), group in _groups(rows).items():
        robots = sorted({r["robot"] for r in group})
        methods = list(dict.fromkeys(r["method"] for r in group))
        tiers = [t for t in _TIER_ORDER if any(r["tier"] == t for r in group)]
        by = {(r["robot"], r["tier"], r["method"]): r for r in group}
        width = 0.8 / len(methods)
        fig, axes = plt.subplots(1, len(robots), figsize=(max(4.0, 1.2 * len(tiers) * len(methods)) * len(robots), 3.6))
        for ax, robot in zip(axes if len(robots) > 1 else [axes], robots):
            for i, method in enumerate(methods):
                xs, ys, lo, hi = [], [], [], []
                for j, tier in enumerate(tiers):
                    r = by.get((robot, tier, method))
                    if r is None:
                        continue
                    x = j + (i - (len(methods) - 1) / 2) * width
                    xs.append(x)
                    ys.append(r["sr"])
                    lo.append(max(0.0, r["sr"] - r["sr_lo"]))  # clamped: matplotlib refuses a negative bar
                    hi.append(max(0.0, r["sr_hi"] - r["sr"]))
                    for bound, colour in (("oracle", "tab:green"), ("random", "tab:red")):
                        if r[f"{bound}_sr"] is not None:
                            first = i == 0 and j == 0
                            ax.scatter(
                                [x], [r[f"{bound}_sr"]], marker="_", s=500, linewidths=3, color=colour, zorder=3,
                                label=f"{bound} SR" if first else None,
                            )  # fmt: skip
                ax.bar(xs, ys, width=width * 0.95, yerr=[lo, hi], capsize=3, label=method)
            ax.set_xticks(range(len(tiers)), tiers)
            ax.set_ylim(0, 1.05)
            ax.set_ylabel("success rate (Wilson 95% CI)")
            ax.set_title(f"{robot}, {vlm}, {mode}" + (f", {settings}" if settings else ""))
            ax.legend(fontsize=8)
        fig.tight_layout()
        tag = f"{vlm}_{mode}" + (f"_{settings}" if settings else "")
        tag = "".join(c if c.isalnum() or c in "._-" else "-" for c in tag)
        path = out / f"plot_bench_{tag}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written

"""``apvlm report DIR``: tables laid out like the paper's Table I, CSV, LaTeX and plots.

Aggregates over the episodes of one (robot, VLM, mode, agent settings) group, per scene and
method, every column of the paper's Table I with the paper's number beside ours:

- **SR**: successes / episodes, with a Wilson 95 % interval; an episode succeeds when its final
  answer matches one of the scene's accepted answers (:meth:`apvlm.core.scene.Scene.accepts`).
- **TLP**: mean camera path length [m] over all episodes; **TLPS**: over the successful ones.
  Both in one of two conventions (``tlp``): ``ready`` (the default, the paper's: from the arm's
  ready configuration through the home view) or ``home`` (from the home view).
- **PE**, **OE**: mean final position [m] and orientation [deg] error to the reference view
  (``reference``): ``best-view`` (the default: the trial's best view of the target,
  :mod:`apvlm.episode.reference`) or ``goal`` (the scene file's hand-picked ``[goal]``).
- **OSR**: the fraction (and, as the paper's table gives it, the count) of episodes with a
  viewpoint (where the camera stopped and looked) within 0.1 m of the reference view. The
  paper's counts are printed as it gives them, and its 3DxN Scene 1 count, 11 for ten trials,
  is flagged.
- Ours only: VLM calls, re-asks (calls that are not iterations), tokens, cost and wall time per
  episode (means).

When the episodes' scenes have tiers (a benchmark set's, ``apvlm eval --protocol bench``), a
benchmark table comes first: per tier, robot and method, the VLM's SR beside the oracle's and
the random policy's and the scenes' mean difficulty (:mod:`apvlm.app.bench_table`), also in
``bench.csv`` and a plot.

Each table's header states what ran (robot, VLM and its sampling, the iteration budget, the
TLP convention, the reference view) and each column's footnote names where our definition differs from the paper's;
the definitions are in docs/metrics.md.
"""

from __future__ import annotations

import csv
import io
import itertools
import os
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from apvlm.app.bench_table import bench_markdown, bench_plots, bench_rows, write_bench_csv
from apvlm.core.errors import ConfigError
from apvlm.core.files import write_atomic
from apvlm.core.geometry import look_down_rotation, rotation_angle
from apvlm.episode.actions import ACTION_SPACES
from apvlm.episode.reference import REFERENCES, reference_kind
from apvlm.methods.registry import REGISTRY
from apvlm.records.results import RESULTS_FILE, ResultsFile, ResultsLine
from apvlm.records.summary import TLP_CONVENTIONS, summarise
from apvlm.vlm.usage import MAX_TOKENS_PER_REPLY

__all__ = ["MAX_PLOTTED_SCENES", "PAPER", "footnotes", "oe_bounds_deg", "report_rows", "write_report"]

# The paper's numbers. Table I (UR5, Exp1, ten trials per cell): method -> scene ->
# (SR, TLP, TLPS, PE, OE or None, OSR count). Exp2 (Panda, five trials): successes per scene.
_T1 = {
    "NAP": ((0.0, 0.82, 0.0, 0.21, None, 0), (0.0, 0.83, 0.0, 0.26, None, 0)),
    "2DA": ((1.0, 1.09, 1.09, 0.13, None, 9), (0.2, 1.98, 2.05, 0.30, None, 4)),
    "2DNA": ((1.0, 0.78, 0.78, 0.129, None, 0), (0.2, 2.33, 3.51, 0.44, None, 1)),
    "3DD": ((0.8, 1.36, 1.11, 0.173, None, 3), (0.3, 2.21, 1.94, 0.21, None, 3)),
    "3DC": ((0.9, 1.00, 0.93, 0.155, None, 2), (0.2, 2.39, 2.00, 0.26, None, 6)),
    "3Dx": ((0.8, 0.948, 0.85, 0.09, 82.78, 10), (0.5, 1.30, 1.13, 0.15, 39.92, 8)),
    "3DxN": ((0.8, 0.956, 0.95, 0.08, 56.22, 11), (0.4, 1.46, 1.14, 0.22, 80.46, 4)),
    "3Dxy": ((0.5, 0.961, 0.81, 0.138, 85.97, 9), (0.1, 1.68, 0.98, 0.19, 133.66, 8)),
}
_FIELDS = ("sr", "tlp", "tlps", "pe", "oe", "osr_count")
_T1_TRIALS = 10
_T1_SCENES = ("tin_upright", "mug_inclined")
PAPER: dict[tuple[str, str], dict[str, float | None]] = {
    (method, scene): dict(zip(_FIELDS, cells[i])) for method, cells in _T1.items() for i, scene in enumerate(_T1_SCENES)
}
for _scene, (_apvlm, _tgcsr) in {"golfball_mug": (5, 0), "strawberry_cup": (5, 0), "lego_cup_inclined": (1, 0)}.items():
    PAPER[("3Dx", _scene)] = {"sr": _apvlm / 5}
    PAPER[("TGCSR", _scene)] = {"sr": _tgcsr / 5}

_METHOD_ORDER = ["NAP", "2DA", "2DNA", "3DD", "3DC", "3Dx", "3DxN", "3Dxy", "TGCSR", "NBV"]
_PAPER_SCENES = {
    "tin_upright": "Exp1 Scene 1",
    "mug_inclined": "Exp1 Scene 2",
    "golfball_mug": "Exp2 Scene 1",
    "strawberry_cup": "Exp2 Scene 2",
    "lego_cup_inclined": "Exp2 Scene 3",
}
_PAPER_OE_MAX = max(cells[i][4] or 0.0 for cells in _T1.values() for i in range(2))


# Report column -> statistic of apvlm.records.summary, in the CSV's column order.
_COLUMNS = (
    ("tlp", "tlp"),
    ("tlps", "tlps"),
    ("pe", "pe"),
    ("oe", "oe_deg"),
    ("calls", "vlm_calls"),
    ("reasks", "reasks"),
    ("tokens", "tokens"),
    ("cost", "cost_usd"),
    ("wall", "wall_time_s"),
    ("steps_success", "steps_success"),
)

_DOCS = "docs/metrics.md"


def oe_bounds_deg(rotation_deg: float = 35.0) -> dict[str, float]:
    """The largest orientation errors [deg] the paper's rotations can produce, computed.

    The camera looks straight down and turns by 0 or +-``rotation_deg`` about base x (3Dx,
    3DxN) and, for 3Dxy, also about base y (:func:`apvlm.core.geometry.look_down_rotation`);
    no action turns it about the vertical. Returns ``x_from_down`` and ``xy_from_down`` (the
    largest angle from the look-down orientation: what OE can be against a look-down goal) and
    ``x_between`` and ``xy_between`` (the largest angle between two reachable orientations: what
    OE can be against any goal an action could reach). 35 deg gives 35.0, 49.1, 70.0 and 95.7.
    """
    step = np.deg2rad(rotation_deg)
    down = look_down_rotation()
    xs = [look_down_rotation(rot_x_rad=a) for a in (-step, 0.0, step)]
    xys = [look_down_rotation(rot_x_rad=a, rot_y_rad=b) for a in (-step, 0.0, step) for b in (-step, 0.0, step)]

    def most(pairs) -> float:
        return float(np.rad2deg(max(rotation_angle(a, b) for a, b in pairs)))

    return {
        "x_from_down": most((R, down) for R in xs),
        "xy_from_down": most((R, down) for R in xys),
        "x_between": most(itertools.product(xs, xs)),
        "xy_between": most(itertools.product(xys, xys)),
    }


def _tlp_note(tlp: str) -> str:
    if tlp == "ready":
        return (
            "convention `ready` (the paper's, as far as its numbers show): the planned camera path from the arm "
            "model's ready configuration (its keyframe) to the home view, plus the episode's path from there. "
            "The paper never defines where its lengths start, but gives NAP, which never moves, 0.82-0.83 m, so "
            "its lengths include travel before the home view. Our ready configuration is not the paper's (it "
            "does not say which it used)."
        )
    return (
        "convention `home`: the camera path from the home view only, so NAP is 0. The paper's lengths include "
        "travel before the home view (its NAP is 0.82-0.83 m without moving): use `--tlp ready` to compare."
    )


def _reference_note(reference: str) -> str:
    if reference == "best-view":
        return (
            "the trial's reference view: of the 3Dx lattice's poses (every 0.1 m, looking down or tilted ±35° "
            "about x: poses 3Dx, 3DxN and 3Dxy can take exactly), the one reachable from home that shows the "
            "target over the most pixels (docs/metrics.md)"
        )
    return "the scene file's hand-picked `[goal]` view, its position moved with the trial's jitter"


def footnotes(tlp: str = "ready", reference: str = "best-view") -> dict[str, str]:
    """Per column, where our definition or convention differs from the paper's (docs/metrics.md)."""
    b = oe_bounds_deg()
    where = _reference_note(reference)
    return {
        "sr": (
            "An episode succeeds when its final answer (confidence at or above the threshold, 0.7) is one of "
            'the scene\'s accepted answers; the paper: "the percentage of times the agent correctly answered" '
            "(printed as a fraction). Wilson 95 % interval in brackets."
        ),
        "tlp": f"Mean over all episodes, mean ± sd; {_tlp_note(tlp)}",
        "tlps": (
            f"As TLP, over the successful episodes (same convention, `{tlp}`). – where none succeeded; the "
            "paper prints 0.0 there."
        ),
        "pe": (
            f"Distance from the camera's final position to {where} (`--reference {reference}`). The paper's "
            '"target position" is not defined; see the PE entry of docs/metrics.md. Its NAP, which never '
            "moves, has a PE of 0.21-0.26 m; from the home view (0.8 m up) ours is 0.5-0.7 m with either "
            "reference, and a 2D space's camera, always 0.3 m up, cannot reach a lower reference."
        ),
        "oe": (
            "Angle of the rotation between the camera's final orientation and the reference view's (the same as "
            'PE\'s; rotation matrices, so q and -q agree); the paper: "the mean quaternion error". As the paper, '
            "we print it only for the spaces that rotate (3Dx, 3DxN, 3Dxy; – for the others, whose look-down "
            "views cannot match a tilted reference; the records keep every episode's value). No action turns "
            "the camera about the vertical, so from a look-down goal "
            f"OE is at most {b['x_from_down']:.1f}° (3Dx, 3DxN) and {b['xy_from_down']:.1f}° (3Dxy), and between "
            f"any two reachable orientations at most {b['x_between']:.1f}° and {b['xy_between']:.1f}°; the "
            f"paper's means, up to {_PAPER_OE_MAX:.2f}°, exceed what ±35° rotations can produce."
            + (
                " Every pose of the reference lattice is one 3Dx, 3DxN and 3Dxy can take, so their OE carries no "
                "error their actions cannot remove."
                if reference == "best-view"
                else ""
            )
        ),
        "osr": (
            "Episodes with a viewpoint (a place where the camera stopped and a view was taken, home included; "
            "not the points it passed through) within 0.1 m of the reference view's position, of the episodes "
            'run; the paper: "the success rate when the agent stops at the closest point to the goal along its '
            "trajectory\", printed as a count. See the OSR entry of docs/metrics.md. The reference lattice's "
            "step is the margin (0.1 m), so a viewpoint on a neighbouring lattice point counts and one 1 mm "
            "further does not; the oracle, which stops at the first view that shows the target well enough, is "
            "no upper bound on OSR. The paper's 3DxN Scene 1 count is 11 of 10 trials, as printed (flagged !)."
        ),
        "reasks": (
            "Ours only: VLM calls that are not iterations: the policy asked again after an invalid, revisiting "
            "or refused action, and a second reply asked for after one that failed validation."
        ),
    }


def _method_rank(method: str) -> tuple[int, str]:
    return (_METHOD_ORDER.index(method) if method in _METHOD_ORDER else len(_METHOD_ORDER), method)


def _scene_rank(scene: str) -> tuple[int, str]:
    """The paper's scenes in its order (Exp1 Scene 1 first), then the others by name."""
    order = list(_PAPER_SCENES)
    return (order.index(scene) if scene in order else len(order), scene)


def _robot_text(line: ResultsLine) -> str:
    hw = line.hardware
    if hw is None:
        return f"{line.robot} (simulated)"
    return f"{line.robot} twin of the real arm {hw.arm}" + (" (dry run: the arm never moved)" if hw.dry_run else "")


def _budget_of(line: ResultsLine) -> str:
    """The line's iteration budget in words; a TGCSR episode's is its question rounds."""
    if line.method.startswith("TGCSR"):
        return f"{line.config.max_iterations} rounds"
    return line.config.describe_budget()


def report_rows(lines: list[ResultsLine], *, tlp: str = "ready", reference: str = "best-view") -> list[dict[str, Any]]:
    """One row per (robot, vlm, mode, agent settings, scene, method) with the statistics of the
    module docs and the paper's numbers, from :func:`apvlm.records.summary.summarise`.

    Args:
        lines: The results lines.
        tlp: The TLP convention, ``ready`` or ``home`` (:data:`apvlm.records.summary.TLP_CONVENTIONS`).
        reference: What PE, OE and OSR are measured against, ``best-view`` or ``goal``
            (:data:`apvlm.episode.reference.REFERENCES`).
    """
    groups = summarise(
        lines,
        lambda r: (str(r.robot), str(r.vlm), r.mode, r.agent_text, r.scene, r.method),
        tlp=tlp,
        reference=reference,
    )
    lines_of: dict[tuple[str, ...], list[ResultsLine]] = defaultdict(list)
    for r in lines:
        lines_of[(str(r.robot), str(r.vlm), r.mode, r.agent_text, r.scene, r.method)].append(r)
    rows = []
    for g in groups:
        robot, vlm, mode, settings, scene, method = g.key
        lo, hi = g.interval
        members = lines_of[g.key]
        row: dict[str, Any] = {
            "robot": robot,
            "vlm": vlm,
            "mode": mode,
            "agent": settings,
            "scene": scene,
            "method": method,
            "ran_on": "; ".join(sorted({_robot_text(r) for r in members})),
            "budget": "; ".join(sorted({_budget_of(r) for r in members})),
            "tlp_convention": tlp,
            "reference": reference,
            "n": g.n,
            "successes": g.successes,
            "sr": g.rate,
            "sr_lo": lo,
            "sr_hi": hi,
            "osr": g.osr,
            "osr_count": g.oracle_hits,
        }
        for column, statistic in _COLUMNS:
            row[column], row[f"{column}_sd"] = g.stats[statistic]
        if method in ACTION_SPACES and not ACTION_SPACES[method].rotations:
            row["oe"] = row["oe_sd"] = None  # as the paper: no OE for a space that only looks down
        paper = PAPER.get((method, scene), {})
        row["paper_source"] = "" if not paper else "Table I" if scene in _T1_SCENES else "Exp2"
        for field in _FIELDS:
            row[f"paper_{field}"] = paper.get(field)
        rows.append(row)
    rows.sort(
        key=lambda r: (r["robot"], r["vlm"], r["mode"], r["agent"], _scene_rank(r["scene"]), _method_rank(r["method"]))
    )
    return rows


def _num(value: float | None, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def _mean_sd(row: dict[str, Any], column: str, digits: int = 2) -> str:
    """``mean ± sd`` of a column, or ``–`` without a mean."""
    if row[column] is None:
        return "–"
    return f"{_num(row[column], digits)} ± {_num(row[f'{column}_sd'], digits)}"


def _paper(row: dict[str, Any], field: str, digits: int = 2) -> str:
    """`` (paper: x)`` for a cell the paper reports; ``(paper: –)`` where Table I has the row but
    prints no number (OE of the spaces without rotations); nothing where the paper has no such
    cell (Exp2 gives success rates only)."""
    source = row["paper_source"]
    if not source or (source == "Exp2" and field != "sr"):
        return ""
    value = row[f"paper_{field}"]
    if field == "osr_count":
        flag = " !" if value > _T1_TRIALS else ""
        return f" (paper: {value:d}{flag})"
    return f" (paper: {_num(value, digits)})"


def _groups(rows: list[dict[str, Any]]) -> dict[tuple[str, str, str, str], list[dict[str, Any]]]:
    groups: dict[tuple[str, str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(r["robot"], r["vlm"], r["mode"], r["agent"])].append(r)
    return groups


def _sampling(folder: Path, vlm: str, lines: list[ResultsLine]) -> str:
    """How the group's VLM sampled, as its first recorded call says."""
    policy = REGISTRY.ground_truth(vlm)
    if policy is not None:
        return f"`{vlm}` is a ground-truth baseline reading the simulator, {policy.description}: no model, no sampling"
    from apvlm.vlm.call_log import read_call_log

    for line in lines:
        try:
            calls = read_call_log(folder / line.episode_dir)
        except Exception:  # a moved or pruned episode folder: try the next
            continue
        if calls:
            params = calls[0].params
            parts = []
            if "temperature" in params:
                parts.append(f"temperature {params['temperature']}")
            if "top_p" in params:
                parts.append(f"top_p {params['top_p']}")
            if "seed" in params:
                parts.append("the trial's seed as sampling seed (trial i: seed base_seed + i)")
            said = ", ".join(parts) or "the provider's defaults"
            return f"`{vlm}` ({calls[0].backend}: {calls[0].model}), {said}, as its calls recorded"
    return f"`{vlm}`: sampling not recorded (no call log found)"


def _budget_text(budget: str) -> str:
    out = []
    for part in budget.split("; "):
        count, _, kind = part.partition(" ")
        if kind == "rounds":
            out.append(f"TGCSR: at most {count} question rounds")
        elif kind == "moves":
            out.append(f"{count} moves, each followed by an analyzer verdict (at most {int(count) + 1} verdicts)")
        else:
            out.append(f"{count} analyzer verdicts, home included (at most {int(count) - 1} moves)")
    return "; ".join(out)


def _doc_link(folder: Path) -> str:
    """A link to docs/metrics.md: relative to the report when apvlm runs from its checkout."""
    docs = Path(__file__).resolve().parents[3] / _DOCS
    if docs.is_file():
        return f"[{_DOCS}]({os.path.relpath(docs, folder.resolve())})"
    return f"`{_DOCS}` (in the apvlm repository)"


def _markdown(
    rows: list[dict[str, Any]],
    *,
    source: str,
    folder: Path,
    lines: list[ResultsLine],
    tlp: str,
    reference: str,
    bench: str = "",
) -> str:
    notes = footnotes(tlp, reference)
    doc = _doc_link(folder)
    out = [
        "# Sweep summary\n",
        f"From `{source}`. SR with its Wilson 95 % interval; TLP, TLPS, PE in metres, OE in degrees "
        "(mean ± sd); OSR as count/episodes. Numbers labelled *paper* are the paper's (Table I: Exp1 on a UR5 "
        "(CB3), ten trials per cell; Exp2: a Franka Panda, five trials, success rates only). Every metric's "
        f"definition, the paper's wording beside it and what it leaves open: {doc}.\n",
        f"- **TLP convention**: `{tlp}`; TLPS follows it (the other: `apvlm report --tlp "
        f"{next(c for c in TLP_CONVENTIONS if c != tlp)}`).",
        f"- **Reference view** (PE, OE, OSR): `{reference}`, {_reference_note(reference)} (the other: "
        f"`apvlm report --reference {next(c for c in REFERENCES if c != reference)}`).",
        "- **The paper's run**: GPT-4o on a real UR5 (Table I) and Franka Panda (Exp2); it states no "
        "sampling settings (temperature, seed) and no TLP convention.",
        f"- **OE**: the paper's means (up to {_PAPER_OE_MAX:.2f}°) exceed what ±35° rotations about x and y "
        f"can produce from a look-down view (at most {oe_bounds_deg()['xy_from_down']:.1f}° from the look-down "
        "orientation; see the OE footnote).",
        "- **OSR**: the paper's 3DxN Scene 1 count is 11 of 10 trials, as printed; it is flagged `!`.\n",
    ]
    if bench:
        out.append(bench)
    by_group: dict[tuple[str, str, str, str], list[ResultsLine]] = defaultdict(list)
    for line in lines:
        by_group[(str(line.robot), str(line.vlm), line.mode, line.agent_text)].append(line)
    for (robot, vlm, mode, settings), group in _groups(rows).items():
        members = by_group[(robot, vlm, mode, settings)]
        ran_on = "; ".join(sorted({g for r in group for g in r["ran_on"].split("; ")}))
        budget = "; ".join(sorted({b for r in group for b in r["budget"].split("; ")}))
        out.append(f"## {robot}, VLM `{vlm}`, {mode}" + (f", {settings}" if settings else "") + "\n")
        out.append(f"- **Robot**: {ran_on}. The paper's Table I ran on a UR5 (CB3), its Exp2 on a Franka Panda.")
        out.append(f"- **VLM and sampling**: {_sampling(folder, vlm, members)}.")
        out.append(f"- **Iteration budget**: {_budget_text(budget)} (`--budget`, `--max-iterations`).")
        implausible = sum(m.metrics.implausible_usage_calls for m in members)
        if implausible:
            out.append(
                f"- **Token counts**: {implausible} call(s) got token counts from the server that cannot be true "
                f"(negative, or above {MAX_TOKENS_PER_REPLY:,} per reply); they count as unknown, so the tokens "
                "and cost columns are lower bounds and `--budget-usd` could not count them (`usage_note` in the "
                "episodes' calls.jsonl)."
            )
        out.append(f"- **TLP convention**: `{tlp}`; **reference view**: `{reference}`.")
        out.append(
            "- **Agent settings**: " + (f"`{settings}`, the rest" if settings else "all") + " at their defaults."
        )
        out.append(
            "- **Our choices the paper does not make**: the 3D grid's vertices are labelled `(x; y; z)` with a "
            "colour per level unless `labels=xy` (the paper's `(x; y)`); a 2D vertex puts the camera 0.3 m "
            "above the table, looking down (the paper's 2D grid lies 0.1 m up); see the README.\n"
        )
        for scene in sorted({r["scene"] for r in group}, key=_scene_rank):
            paper_name = f" (the paper's {_PAPER_SCENES[scene]})" if scene in _PAPER_SCENES else ""
            out.append(f"### {scene}{paper_name}\n")
            out.append(
                "| method | n | SR [95% CI] [^sr] | TLP (m) [^tlp] | TLPS (m) [^tlps] | PE (m) [^pe] | OE (deg) [^oe] "
                "| OSR [^osr] | calls | re-asks [^reasks] | tokens | cost ($) | wall (s) |"
            )
            out.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
            for r in (r for r in group if r["scene"] == scene):
                out.append(
                    f"| {r['method']} | {r['n']} | {r['sr']:.2f} [{r['sr_lo']:.2f}, {r['sr_hi']:.2f}]{_paper(r, 'sr')} "
                    f"| {_mean_sd(r, 'tlp')}{_paper(r, 'tlp')} "
                    f"| {_num(r['tlps'])}{_paper(r, 'tlps')} "
                    f"| {_mean_sd(r, 'pe')}{_paper(r, 'pe')} "
                    f"| {_mean_sd(r, 'oe', 1)}{_paper(r, 'oe')} "
                    f"| {r['osr_count']}/{r['n']}{_paper(r, 'osr_count')} "
                    f"| {_num(r['calls'], 1)} | {_num(r['reasks'], 1)} | {_num(r['tokens'], 0)} "
                    f"| {_num(r['cost'], 4)} | {_num(r['wall'], 1)} |"
                )
            out.append("")
    for name, text in notes.items():
        out.append(f"[^{name}]: {text} ({doc})")
    return "\n".join(out) + "\n"


def _tex(text: str) -> str:
    for plain, escaped in (("\\", "\\textbackslash{}"), ("_", "\\_"), ("%", "\\%"), ("&", "\\&"), ("`", "")):
        text = text.replace(plain, escaped)
    return text


def _latex(rows: list[dict[str, Any]], *, tlp: str, reference: str) -> str:
    notes = footnotes(tlp, reference)
    out = [
        "% apvlm report: ours, and in brackets the paper's Table I (UR5, ten trials) or Exp2 (Panda) number.",
        f"% TLP convention: {tlp}; reference view: {reference}. Definitions and conventions: {_DOCS}.",
    ]
    for (robot, vlm, mode, settings), group in _groups(rows).items():
        scenes = sorted({r["scene"] for r in group}, key=_scene_rank)
        methods = sorted({r["method"] for r in group}, key=_method_rank)
        by = {(r["method"], r["scene"]): r for r in group}
        budget = "; ".join(sorted({b for r in group for b in r["budget"].split("; ")}))
        ran_on = "; ".join(sorted({g for r in group for g in r["ran_on"].split("; ")}))
        cols = "|l|" + "c|c|c|c||" * len(scenes)
        out.append(f"% {robot}, {vlm}, {mode}" + (f", {settings}" if settings else ""))
        out.append("\\begin{tabular}{" + cols.rstrip("|").rstrip("|") + "|}\n\\hline")
        out.append(
            "\\textbf{Method} & "
            + " & ".join(f"\\multicolumn{{4}}{{c|}}{{\\textbf{{{_tex(s)}}}}}" for s in scenes)
            + " \\\\ \\hline"
        )
        out.append(" & " + " & ".join(["SR & TLP, TLPS & PE, OE & OSR"] * len(scenes)) + " \\\\ \\hline")
        for m in methods:
            cells = []
            for s in scenes:
                r = by.get((m, s))
                if r is None:
                    cells.append(" & & & ")
                    continue
                cells.append(
                    f"{r['sr']:.2f}{_tex_paper(r, 'sr')} & "
                    f"\\{{{_num(r['tlp'])}, {_num(r['tlps'])}\\}}{_tex_pair(r, 'tlp', 'tlps')} & "
                    f"\\{{{_num(r['pe'])}, {_num(r['oe'], 1)}\\}}{_tex_pair(r, 'pe', 'oe')} & "
                    f"{r['osr_count']}{_tex_paper(r, 'osr_count')}"
                )
            out.append(f"{_tex(m)} & " + " & ".join(cells) + " \\\\ \\hline")
        out.append("\\end{tabular}")
        out.append(
            "\\par\\footnotesize "
            + _tex(
                f"{ran_on}; VLM {vlm}, {mode}; budget: {_budget_text(budget)}. In brackets: the paper's number "
                "(Table I ran on a UR5). "
            )
            + " ".join(_tex(f"{name.upper()}: {text}") for name, text in notes.items())
            + f" See {_tex(_DOCS)}.\\normalsize\n"
        )
    return "\n".join(out).replace("–", "--").replace("±", "$\\pm$").replace("°", "$^\\circ$")


def _tex_paper(r: dict[str, Any], field: str) -> str:
    text = _paper(r, field)
    return "" if not text else " [" + text.removeprefix(" (paper: ").removesuffix(")").replace(" !", "!") + "]"


def _tex_pair(r: dict[str, Any], a: str, b: str) -> str:
    if r["paper_source"] != "Table I":
        return ""
    return f" [\\{{{_num(r[f'paper_{a}'])}, {_num(r[f'paper_{b}'])}\\}}]"


MAX_PLOTTED_SCENES = 12
"""The most scenes a group's per-scene plots draw; a group of more (a benchmark set's 60) gets
none: its tables list every scene, and a benchmark's own plot (``plot_bench_*.png``) sums it up."""


def _plots(rows: list[dict[str, Any]], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for (robot, vlm, mode, settings), group in _groups(rows).items():
        scenes = sorted({r["scene"] for r in group})
        if len(scenes) > MAX_PLOTTED_SCENES:
            continue  # bars no one can tell apart, under a legend taller than the plot
        methods = sorted({r["method"] for r in group}, key=_method_rank)
        by = {(r["method"], r["scene"]): r for r in group}
        tag = f"{robot}_{vlm}_{mode}" + (f"_{settings}" if settings else "")
        tag = "".join(c if c.isalnum() or c in "._-" else "-" for c in tag)
        width = 0.8 / max(1, len(scenes))
        for metric, label, fname in (
            ("sr", "success rate (Wilson 95% CI)", "sr"),
            ("tlp", f"camera path length TLP (m, {group[0]['tlp_convention']}, mean ± sd)", "tlp"),
            ("steps_success", "iterations to success (mean ± sd)", "steps"),
        ):
            fig, ax = plt.subplots(figsize=(max(6, 0.9 * len(methods) * max(1, len(scenes)) / 1.5), 3.6))
            for i, scene in enumerate(scenes):
                xs, ys, err_lo, err_hi, paper_x, paper_y = [], [], [], [], [], []
                for j, m in enumerate(methods):
                    r = by.get((m, scene))
                    if r is None or r[metric] is None:
                        continue
                    x = j + (i - (len(scenes) - 1) / 2) * width
                    xs.append(x)
                    ys.append(r[metric])
                    if metric == "sr":  # clamped: matplotlib refuses a negative bar, even -1e-16
                        err_lo.append(max(0.0, r["sr"] - r["sr_lo"]))
                        err_hi.append(max(0.0, r["sr_hi"] - r["sr"]))
                    else:
                        sd = r[f"{metric}_sd"] or 0.0
                        err_lo.append(sd)
                        err_hi.append(sd)
                    if metric in ("sr", "tlp") and r[f"paper_{metric}"] is not None:
                        paper_x.append(x)
                        paper_y.append(r[f"paper_{metric}"])
                ax.bar(xs, ys, width=width * 0.95, yerr=[err_lo, err_hi], capsize=3, label=scene)
                if paper_x:
                    ax.scatter(
                        paper_x, paper_y, marker="_", s=200, color="black", zorder=3, label="paper" if i == 0 else None
                    )
            ax.set_xticks(range(len(methods)), methods)
            ax.set_ylabel(label)
            if metric == "sr":
                ax.set_ylim(0, 1.05)
            ax.set_title(f"{robot}, {vlm}, {mode}" + (f", {settings}" if settings else ""))
            ax.legend(fontsize=8)
            fig.tight_layout()
            path = out / f"plot_{fname}_{tag}.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            written.append(path)
    return written


def write_report(
    folder: str | Path, *, tlp: str = "ready", reference: str = "best-view"
) -> dict[str, Path | list[Path]]:
    """Write ``summary.md``, ``summary.csv``, ``summary.tex`` and the plots into ``folder``; and
    ``bench.csv`` with its plot when the episodes' scenes have tiers (:mod:`apvlm.app.bench_table`).

        Args:
            folder: The sweep folder (``results.jsonl``).
            tlp: The TLP convention, ``ready`` (the paper's) or ``home``.
            reference: The reference view of PE, OE and OSR, ``best-view`` (derived) or ``goal``.

        Raises:
            ConfigError: The folder holds no ``results.jsonl`` with episodes, or ``tlp`` or
                ``reference`` is not a convention.
            RecordVersionError: A line of ``results.jsonl`` was written in another schema version
                (unreadable lines are skipped: :meth:`~apvlm.records.results.ResultsFile.read`).
    """
    folder = Path(folder)
    if tlp not in TLP_CONVENTIONS:
        raise ConfigError(f"the TLP convention must be 'ready' or 'home', not {tlp!r}")
    reference_kind(reference)
    lines = ResultsFile(folder / RESULTS_FILE).load()
    if not lines:
        raise ConfigError(f"{folder / 'results.jsonl'} holds no episodes; run `apvlm eval --out {folder}` first")
    rows = report_rows(lines, tlp=tlp, reference=reference)
    bench, left_out = bench_rows(lines, method_rank=_method_rank)
    md = folder / "summary.md"
    text = _markdown(
        rows,
        source=str(folder / RESULTS_FILE),
        folder=folder,
        lines=lines,
        tlp=tlp,
        reference=reference,
        bench=bench_markdown(bench, left_out, lines=lines),
    )
    write_atomic(md, text)
    csv_path = folder / "summary.csv"
    table = io.StringIO()
    writer = csv.DictWriter(table, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    write_atomic(csv_path, table.getvalue())
    tex = folder / "summary.tex"
    write_atomic(tex, _latex(rows, tlp=tlp, reference=reference))
    plots = _plots(rows, folder)
    written: dict[str, Path | list[Path]] = {"markdown": md, "csv": csv_path, "latex": tex}
    if bench:
        written["bench"] = folder / "bench.csv"
        write_bench_csv(bench, folder / "bench.csv")
        plots += bench_plots(bench, folder)
    return {**written, "plots": plots}

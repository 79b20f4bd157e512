"""``apvlm report DIR``: tables laid out like the paper's Table I, CSV, LaTeX and plots.

Aggregates over the episodes of one (robot, VLM, mode) group, per scene and method:

- **SR**: successes / episodes, with a Wilson 95 % interval; an episode succeeds when its final
  answer matches one of the scene's accepted answers (:meth:`apvlm.core.scene.Scene.accepts`).
- **TLP**: mean camera path length [m] over all episodes; **TLPS**: over the successful ones.
- **PE**, **OE**: mean final position [m] and orientation [deg] error to the goal view.
- **OSR**: the fraction (and, as the paper's table gives it, the count) of episodes whose path
  came within 0.1 m of the goal view. The paper's counts are printed as it gives them (its 3DxN
  Scene 1 count is 11 for ten trials).
- Per episode: VLM calls, tokens, cost and wall time (means).

Where the paper reports a number for a cell, it is printed beside ours as ``(paper: x)``.
"""

from __future__ import annotations

import csv
import io
from collections import defaultdict
from pathlib import Path
from typing import Any

from apvlm.core.errors import ConfigError
from apvlm.core.files import write_atomic
from apvlm.records.results import RESULTS_FILE, ResultsFile, ResultsLine
from apvlm.records.summary import summarise

__all__ = ["PAPER", "report_rows", "write_report"]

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
PAPER: dict[tuple[str, str], dict[str, float | None]] = {
    (method, scene): dict(zip(_FIELDS, cells[i]))
    for method, cells in _T1.items()
    for i, scene in enumerate(("tin_upright", "mug_inclined"))
}
for _scene, (_apvlm, _tgcsr) in {"golfball_mug": (5, 0), "strawberry_cup": (5, 0), "lego_cup_inclined": (1, 0)}.items():
    PAPER[("3Dx", _scene)] = {"sr": _apvlm / 5}
    PAPER[("TGCSR", _scene)] = {"sr": _tgcsr / 5}

_METHOD_ORDER = ["NAP", "2DA", "2DNA", "3DD", "3DC", "3Dx", "3DxN", "3Dxy", "TGCSR", "NBV"]


# Report column -> statistic of apvlm.records.summary, in the CSV's column order.
_COLUMNS = (
    ("tlp", "tlp"),
    ("tlps", "tlps"),
    ("pe", "pe"),
    ("oe", "oe_deg"),
    ("calls", "vlm_calls"),
    ("tokens", "tokens"),
    ("cost", "cost_usd"),
    ("wall", "wall_time_s"),
    ("steps_success", "steps_success"),
)


def _method_rank(method: str) -> tuple[int, str]:
    return (_METHOD_ORDER.index(method) if method in _METHOD_ORDER else len(_METHOD_ORDER), method)


def report_rows(lines: list[ResultsLine]) -> list[dict[str, Any]]:
    """One row per (robot, vlm, mode, scene, method) with the statistics of the module docs and the
    paper's numbers, from :func:`apvlm.records.summary.summarise`."""
    groups = summarise(lines, lambda r: (str(r.robot), str(r.vlm), r.mode, r.scene, r.method))
    rows = []
    for g in groups:
        robot, vlm, mode, scene, method = g.key
        lo, hi = g.interval
        row: dict[str, Any] = {
            "robot": robot,
            "vlm": vlm,
            "mode": mode,
            "scene": scene,
            "method": method,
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
        paper = PAPER.get((method, scene), {})
        for field in _FIELDS:
            row[f"paper_{field}"] = paper.get(field)
        rows.append(row)
    rows.sort(key=lambda r: (r["robot"], r["vlm"], r["mode"], r["scene"], _method_rank(r["method"])))
    return rows


def _paper_count(count: int | None) -> str:
    """`` (paper: N)`` after our count, when the paper gives one."""
    return "" if count is None else f" (paper: {count:d})"


def _num(value: float | None, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def _paper(value: float | None, digits: int = 2) -> str:
    return "" if value is None else f" (paper: {value:.{digits}f})"


def _groups(rows: list[dict[str, Any]]) -> dict[tuple[str, str, str], list[dict[str, Any]]]:
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(r["robot"], r["vlm"], r["mode"])].append(r)
    return groups


def _markdown(rows: list[dict[str, Any]], *, source: str) -> str:
    out = [
        f"# Sweep summary\n\nFrom `{source}`. SR with its Wilson 95 % interval; TLP, TLPS, PE in metres, "
        "OE in degrees (mean ± sd); OSR as count/episodes. Numbers in brackets labelled *paper* are the "
        "paper's (Table I: UR5, ten trials; Exp2: Panda, five trials).\n"
    ]
    for (robot, vlm, mode), group in _groups(rows).items():
        scenes = sorted({r["scene"] for r in group})
        out.append(f"## {robot}, VLM `{vlm}`, {mode}\n")
        for scene in scenes:
            cell_rows = [r for r in group if r["scene"] == scene]
            out.append(f"### {scene}\n")
            out.append(
                "| method | n | SR [95% CI] | TLP, TLPS (m) | PE (m), OE (deg) | OSR | calls | tokens | "
                "cost ($) | wall (s) |"
            )
            out.append("|---|---|---|---|---|---|---|---|---|---|")
            for r in cell_rows:
                out.append(
                    f"| {r['method']} | {r['n']} | {r['sr']:.2f} [{r['sr_lo']:.2f}, {r['sr_hi']:.2f}]"
                    f"{_paper(r['paper_sr'])} | {_num(r['tlp'])} ± {_num(r['tlp_sd'])}, {_num(r['tlps'])}"
                    f"{_paper(r['paper_tlp'])} | {_num(r['pe'])}, {_num(r['oe'], 1)}{_paper(r['paper_pe'])} | "
                    f"{r['osr_count']}/{r['n']}{_paper_count(r['paper_osr_count'])} | "
                    f"{_num(r['calls'], 1)} | {_num(r['tokens'], 0)} | {_num(r['cost'], 4)} | {_num(r['wall'], 1)} |"
                )
            out.append("")
    return "\n".join(out) + "\n"


def _latex(rows: list[dict[str, Any]]) -> str:
    out = []
    for (robot, vlm, mode), group in _groups(rows).items():
        scenes = sorted({r["scene"] for r in group})
        methods = sorted({r["method"] for r in group}, key=_method_rank)
        by = {(r["method"], r["scene"]): r for r in group}
        cols = "|l|" + "c|c|c|c||" * len(scenes)
        out.append(f"% {robot}, {vlm}, {mode}")
        out.append("\\begin{tabular}{" + cols.rstrip("|").rstrip("|") + "|}\n\\hline")
        out.append(
            "\\textbf{Method} & "
            + " & ".join(f"\\multicolumn{{4}}{{c|}}{{\\textbf{{{s.replace('_', chr(92) + '_')}}}}}" for s in scenes)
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
                    f"{r['sr']:.2f} & \\{{{_num(r['tlp'])}, {_num(r['tlps'])}\\}} & "
                    f"\\{{{_num(r['pe'])}, {_num(r['oe'], 1)}\\}} & {r['osr_count']}"
                )
            out.append(f"{m} & " + " & ".join(cells) + " \\\\ \\hline")
        out.append("\\end{tabular}\n")
    return "\n".join(out).replace("–", "--")


def _plots(rows: list[dict[str, Any]], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for (robot, vlm, mode), group in _groups(rows).items():
        scenes = sorted({r["scene"] for r in group})
        methods = sorted({r["method"] for r in group}, key=_method_rank)
        by = {(r["method"], r["scene"]): r for r in group}
        tag = f"{robot}_{vlm}_{mode}".replace(":", "-").replace("/", "-")
        width = 0.8 / max(1, len(scenes))
        for metric, label, fname in (
            ("sr", "success rate (Wilson 95% CI)", "sr"),
            ("tlp", "camera path length TLP (m, mean ± sd)", "tlp"),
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
                    if metric == "sr":
                        err_lo.append(r["sr"] - r["sr_lo"])
                        err_hi.append(r["sr_hi"] - r["sr"])
                        if r["paper_sr"] is not None:
                            paper_x.append(x)
                            paper_y.append(r["paper_sr"])
                    else:
                        sd = r[f"{metric}_sd"] or 0.0
                        err_lo.append(sd)
                        err_hi.append(sd)
                ax.bar(xs, ys, width=width * 0.95, yerr=[err_lo, err_hi], capsize=3, label=scene)
                if paper_x:
                    ax.scatter(
                        paper_x, paper_y, marker="_", s=200, color="black", zorder=3, label="paper" if i == 0 else None
                    )
            ax.set_xticks(range(len(methods)), methods)
            ax.set_ylabel(label)
            if metric == "sr":
                ax.set_ylim(0, 1.05)
            ax.set_title(f"{robot}, {vlm}, {mode}")
            ax.legend(fontsize=8)
            fig.tight_layout()
            path = out / f"plot_{fname}_{tag}.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            written.append(path)
    return written


def write_report(folder: str | Path) -> dict[str, Path | list[Path]]:
    """Write ``summary.md``, ``summary.csv``, ``summary.tex`` and the plots into ``folder``.

    Raises:
        ConfigError: The folder holds no ``results.jsonl`` with episodes.
        RecordError: A line of ``results.jsonl`` is not a results line of this apvlm's schema.
    """
    folder = Path(folder)
    lines = ResultsFile(folder / RESULTS_FILE).load()
    if not lines:
        raise ConfigError(f"{folder / 'results.jsonl'} holds no episodes; run `apvlm eval --out {folder}` first")
    rows = report_rows(lines)
    md = folder / "summary.md"
    write_atomic(md, _markdown(rows, source=str(folder / RESULTS_FILE)))
    csv_path = folder / "summary.csv"
    table = io.StringIO()
    writer = csv.DictWriter(table, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    write_atomic(csv_path, table.getvalue())
    tex = folder / "summary.tex"
    write_atomic(tex, _latex(rows))
    plots = _plots(rows, folder)
    return {"markdown": md, "csv": csv_path, "latex": tex, "plots": plots}

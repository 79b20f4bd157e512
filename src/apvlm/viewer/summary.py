"""Sweep summaries for the sweep page: success rates with Wilson intervals, means of the metrics."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from apvlm.core.stats import wilson_interval

__all__ = ["GroupSummary", "summarise", "method_of"]


def method_of(record: dict[str, Any]) -> str:
    """The method of a results line: ``method`` (sweeps) or the action space (single runs)."""
    return str(record.get("method") or record.get("action_space") or "?")


@dataclass(frozen=True)
class GroupSummary:
    """One row of a summary table.

    Attributes:
        key: The group's values, e.g. ``("3Dx", "oracle")``.
        n: Episodes.
        successes: Episodes answered correctly.
        interval: Wilson 95 % interval of the success rate.
        oracle_hits: Episodes whose path came within 0.1 m of the goal.
        means: Mean of each numeric metric over the group's episodes that have it.
    """

    key: tuple[str, ...]
    n: int
    successes: int
    interval: tuple[float, float]
    oracle_hits: int
    means: dict[str, float | None]

    @property
    def rate(self) -> float:
        """Success rate in [0, 1]."""
        return self.successes / self.n if self.n else 0.0


def _mean(values: Iterable[Any]) -> float | None:
    vals = [float(v) for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)
            and math.isfinite(float(v))]
    return sum(vals) / len(vals) if vals else None


def summarise(records: Sequence[dict[str, Any]], key: Callable[[dict[str, Any]], tuple[str, ...]], *,
              metrics: Sequence[str] = ("tlp", "pe", "oe_deg", "iterations", "vlm_calls", "cost_usd")
              ) -> list[GroupSummary]:
    """Group ``records`` by ``key`` and summarise each group, in sorted key order.

    Args:
        records: Results lines (episode records with ``success`` and ``metrics``).
        key: The grouping, e.g. ``lambda r: (method_of(r), r["vlm"])``.
        metrics: Keys of ``record["metrics"]`` to average.
    """
    groups: dict[tuple[str, ...], list[dict[str, Any]]] = {}
    for r in records:
        groups.setdefault(key(r), []).append(r)
    out = []
    for k in sorted(groups):
        rs = groups[k]
        wins = sum(1 for r in rs if r.get("success"))
        hits = sum(1 for r in rs if (r.get("metrics") or {}).get("oracle_hit"))
        means = {m: _mean((r.get("metrics") or {}).get(m) for r in rs) for m in metrics}
        out.append(GroupSummary(k, len(rs), wins, wilson_interval(wins, len(rs)), hits, means))
    return out

"""Sweep throughput with the oracle, printed as JSON: episodes per minute with 1 and 2 workers,
and (with --table1) the wall time of the whole table1 protocol on this machine.

Run: `python benchmarks/sweep_throughput.py [--table1]`. Each measurement uses a fresh folder.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

from apvlm.app.jobs import protocol_jobs, sweep_jobs
from apvlm.app.sweep import run_sweep


def timed(jobs, workers: int) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        outcome = run_sweep(jobs, folder, workers=workers)
        wall = time.perf_counter() - start
    return {
        "episodes": outcome.finished,
        "failed": outcome.failed,
        "workers": workers,
        "wall_s": round(wall, 1),
        "episodes_per_min": round(60 * outcome.finished / wall, 1),
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--table1", action="store_true", help="also time the full table1 protocol (2 workers)")
    args = parser.parse_args()
    small = sweep_jobs(
        scenes=["tin_upright", "mug_inclined"],
        robots=["ur5e"],
        methods=["3DD", "3Dx", "3Dxy"],
        vlms=["oracle"],
        trials=2,
    )
    report = {"small_sweep": [timed(small, 1), timed(small, 2)]}
    if args.table1:
        report["table1_oracle"] = timed(protocol_jobs("table1", vlm="oracle"), 2)
    print(json.dumps(report, indent=2))

"""What the framework itself costs, against an instant VLM: per iteration, per refused target, at
start-up, per sweep episode, in memory. Prints JSON.

Run: ``python benchmarks/framework.py [--repeats 5] [--table1] [--only PART ...]`` (a few
minutes on a quiet 2-core machine, by estimate; ``--repeats 3`` took 25 minutes at a load average
of 10; ``--table1`` adds the whole Table I protocol, 160 episodes, about 2 minutes when quiet;
``--only`` measures some of the parts, ``runs``, ``refusals``, ``help`` and ``sweep``:
``--only refusals`` takes under a minute). Put another tree first
on ``PYTHONPATH`` to measure its code with the same script: everything is measured from outside
(``apvlm`` subprocesses, the records they write, the public methods of the simulated world), so
the script needs nothing of the code it measures beyond its command line and records.

The VLM is :class:`InstantServer`, an OpenAI-compatible server on loopback that answers every
request at once with a valid reply to its JSON schema (``response_format``): the analyzer never
says it can answer, so every episode runs its 10 moves (11 views), and the policy names an action
of the schema (a vertex of its enum; a point within the bounds its description gives, in half
grid units; a rotation of its enum), drawn from a generator seeded afresh for each run, so every
repeat (and every tree whose requests are the same) gets the same replies. ``apvlm run`` reaches
it through ``OPENAI_BASE_URL`` with ``--vlm openai:gpt-4o``.

The figures (``min`` and ``median`` over ``--repeats`` runs where a figure is repeated):

- ``runs``: one ``apvlm run`` per repeat of each case (``mug_inclined``, seed 0):
    - ``iteration_ms``: the wall time of an iteration, from the start of one analyzer call to the
      next one's, as the calls' records (``episode.json``: ``started_at``) give it, over the 10
      iterations of the run (mean);
    - ``framework_ms``: the same without the time spent inside the iteration's VLM client calls
      (their records' ``latency_s``, which includes encoding the images and the reply schema);
    - ``rgb_render_ms``: one RGB render of the wrist camera (``SimWorld.observe(depth=False)``,
      640 x 480), in this process, with the arm posed by IK at the camera pose of each of the
      run's views after home (median of 3 renders per pose, mean over the poses), measured after
      all the runs;
    - ``framework_renders``: ``framework_ms / rgb_render_ms``; ``beyond_render_renders``:
      ``(framework_ms - rgb_render_ms) / rgb_render_ms``, the iteration's own work apart from the
      one RGB image it needs, in such renders;
    - ``refused_moves``, ``vlm_calls``: of the first run (what the replies led to);
    - ``cold_start_s``: from starting the ``apvlm run`` process to its first chat-completions
      request arriving at the server (the analyzer's call on the home view: the first iteration);
      the compiled model is in the disk cache by then (this script builds its own world of the
      case first), as for every run but the first of a scene after an install or an edit;
    - ``wall_s``: the whole ``apvlm run``, episode page included;
    - ``peak_rss_mib``: the run process's peak resident memory (``ru_maxrss`` from ``wait4``).
      Linux counts in it the resident memory of the process it was forked from, as it was before
      the ``exec``: so every run is made before this process builds a world (a world and the
      pool's idle ones made this figure 530-565 MiB for the runs after the first case).
- ``refused_target_ms``: ``SimWorld.move_camera`` to targets it refuses, timed from the home view
  (3Dx candidates of ``mug_inclined`` seed 0 in a fixed shuffled order; ones outside the
  workspace, refused without planning, skipped; after an accepted one the arm is put back at home
  with ``set_arm_joints``, untimed), among the first 60, up to ``--refusals`` of each kind:
  ``unreachable`` (no IK solution) and ``collision`` (at the goal or on the path): ``n``,
  ``median``, ``max``.
- ``help_ms``: ``apvlm --help`` as a subprocess, 5 times after one untimed.
- ``sweep``: ``apvlm eval --protocol table1 --vlm oracle --trials 2`` (32 episodes; the oracle
  needs no server) with ``--workers`` 1 and 2: ``episodes_per_min`` from the command's start to
  its last results line (``results.jsonl``'s modification time), ``wall_s`` of the whole command
  (reports included), and ``scaling_efficiency`` (the rate at 2 workers over twice the rate at 1).
  ``peak_rss_mib`` is the eval process's (with 1 worker every episode runs in it); with 2 workers,
  ``worker_peak_rss_mib`` is the largest pool worker's (``VmHWM`` from ``/proc``, read every 50 ms).
  ``--table1`` adds ``table1_oracle``: the whole protocol (160 episodes) with 2 workers.

Also printed: the tree measured, whether its bytecode is compiled (``__pycache__``: with
``PYTHONDONTWRITEBYTECODE`` set, a tree without it compiles its modules at every start) and the
load average. The machine's load matters: on a busy machine take the min, and compare trees run
back to back. Progress goes to stderr.
"""

from __future__ import annotations

import argparse
import importlib.util
import itertools
import json
import os
import random
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from datetime import datetime
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import numpy as np

import apvlm
from apvlm.core.scene import load_scene
from apvlm.episode.actions import action_space, candidate_actions, make_grid
from apvlm.records.pose import Pose
from apvlm.world.sim.world import SimWorld

SCENE = "mug_inclined"
SEED = 0
CASES = (("panda", "3Dx"), ("ur5e", "3Dx"), ("panda", "2DA"))
PARTS = ("runs", "refusals", "help", "sweep")
"""What ``--only`` can choose: the apvlm runs, the refused targets, ``--help``, the sweeps."""
MODEL = "gpt-4o"

_NEVER_ANSWERS = {"answerable": False, "answer": "", "confidence": 0.0}
_BOUNDS = re.compile(r"\b([xyz]) in \[(-?[\d.]+), (-?[\d.]+)\]")


def valid_reply(schema: dict[str, Any], rng: random.Random) -> Any:
    """An instance of a provider schema (:func:`apvlm.vlm.schema.provider_schema`): an analyzer that
    cannot answer, a choice from every enum, a point within the bounds its description gives."""
    if "enum" in schema:
        return rng.choice(schema["enum"])
    if "anyOf" in schema:
        return valid_reply(next(s for s in schema["anyOf"] if s.get("type") != "null"), rng)
    kind = schema.get("type")
    if kind == "object":
        props = schema.get("properties", {})
        return {k: _NEVER_ANSWERS[k] if k in _NEVER_ANSWERS else valid_reply(v, rng) for k, v in props.items()}
    if kind == "array":
        bounds = _BOUNDS.findall(schema.get("description", ""))
        if bounds:  # a point in grid units: halves, as a model would pick
            return [rng.randint(round(2 * float(lo)), round(2 * float(hi))) / 2 for _, lo, hi in bounds]
        return [valid_reply(schema.get("items", {}), rng) for _ in range(schema.get("minItems", 0))]
    if kind == "string":
        return "an instant reply"
    if kind in ("number", "integer"):
        return schema.get("minimum", 0)
    return False if kind == "boolean" else None


class InstantServer:
    """A loopback OpenAI-compatible server answering every chat completion at once (see the module docs).

    Python's stdlib server with Nagle's algorithm on, sending headers and body in two writes, adds
    about 40 ms to each request (the second write waits for the client's delayed ACK), so the
    handler turns Nagle off and sends each reply in one write.

    Attributes:
        arrivals: ``(time.perf_counter(), schema name)`` of each chat-completions request, in order.
    """

    def __init__(self) -> None:
        self.arrivals: list[tuple[float, str]] = []
        self._rng = random.Random(0)
        self._lock = threading.Lock()
        server = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"  # keep-alive, as the SDK's client expects
            disable_nagle_algorithm = True

            def log_message(self, *args: Any) -> None:
                pass

            def do_GET(self) -> None:  # the preflight: /v1/models/{id}
                model = self.path.rstrip("/").rsplit("/", 1)[-1]
                self._send({"id": model, "object": "model", "created": 0, "owned_by": "bench"})

            def do_POST(self) -> None:
                arrived = time.perf_counter()
                body = json.loads(self.rfile.read(int(self.headers.get("content-length") or 0)) or b"{}")
                fmt = (body.get("response_format") or {}).get("json_schema") or {}
                with server._lock:
                    server.arrivals.append((arrived, fmt.get("name", "")))
                    content = json.dumps(valid_reply(fmt.get("schema") or {}, server._rng))
                message = {"role": "assistant", "content": content, "refusal": None}
                self._send(
                    {
                        "id": "chatcmpl-bench",
                        "object": "chat.completion",
                        "created": 0,
                        "model": body.get("model", MODEL),
                        "choices": [{"index": 0, "finish_reason": "stop", "message": message}],
                        "usage": {"prompt_tokens": 1000, "completion_tokens": 50, "total_tokens": 1050},
                    }
                )

            def _send(self, payload: dict[str, Any]) -> None:
                data = json.dumps(payload).encode()
                head = f"HTTP/1.1 200 OK\r\ncontent-type: application/json\r\ncontent-length: {len(data)}\r\n\r\n"
                self.wfile.write(head.encode() + data)  # one write

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self._thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self._thread.start()

    @property
    def base_url(self) -> str:
        host, port = self.httpd.server_address[:2]
        return f"http://{host}:{port}/v1"

    def reset(self, seed: int = 0) -> None:
        """Forget the arrivals and seed the replies afresh (before each run)."""
        with self._lock:
            self.arrivals.clear()
            self._rng = random.Random(seed)

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


# -- subprocesses ------------------------------------------------------------------------------


def apvlm_command() -> list[str]:
    """The ``apvlm`` console script beside this Python, or ``python -m apvlm``."""
    script = Path(sys.executable).with_name("apvlm")
    return [str(script)] if script.exists() else [sys.executable, "-m", "apvlm"]


@dataclass
class Child:
    """A finished subprocess: when it started (``time.perf_counter()`` and ``time.time()``), its
    wall time [s], peak resident memory [MiB] (its own, or a waited-for child's if larger), and the
    peak of each of its ``multiprocessing`` workers seen [MiB]."""

    started: float
    started_epoch: float
    wall_s: float
    peak_rss_mib: float
    worker_peaks_mib: dict[int, float] = field(default_factory=dict)


def run_child(args: list[str], env: dict[str, str], *, cwd: str, watch_workers: bool = False) -> Child:
    """Run ``args`` to its end; raise with its stderr when it fails."""
    with tempfile.TemporaryFile() as err:
        started_epoch, started = time.time(), time.perf_counter()
        proc = subprocess.Popen(args, env=env, cwd=cwd, stdout=subprocess.DEVNULL, stderr=err)
        peaks: dict[int, float] = {}
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG if watch_workers else 0)
        while not pid:  # watching the workers: read their peaks every 50 ms until the end
            for worker in _workers(proc.pid):
                peak = _vm_hwm_mib(worker)
                if peak is not None:
                    peaks[worker] = max(peaks.get(worker, 0.0), peak)
            time.sleep(0.05)
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        wall = time.perf_counter() - started
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode != 0:
            err.seek(0)
            raise RuntimeError(f"{' '.join(args)} exited {proc.returncode}:\n{err.read().decode()[-3000:]}")
    return Child(started, started_epoch, wall, usage.ru_maxrss / 1024, peaks)


def _workers(pid: int) -> list[int]:
    try:
        children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return []
    out = []
    for child in children:
        try:
            if b"spawn_main" in Path(f"/proc/{child}/cmdline").read_bytes():
                out.append(int(child))
        except OSError:
            pass
    return out


def _vm_hwm_mib(pid: int) -> float | None:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    match = re.search(r"^VmHWM:\s+(\d+) kB", status, re.MULTILINE)
    return int(match.group(1)) / 1024 if match else None


def child_env(server: InstantServer | None = None) -> dict[str, str]:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    if server is not None:
        env |= {"OPENAI_BASE_URL": server.base_url, "OPENAI_API_KEY": "sk-bench"}
    return env


def spread(values: list[float], digits: int = 1) -> dict[str, float]:
    return {"min": round(min(values), digits), "median": round(statistics.median(values), digits)}


# -- measurements ------------------------------------------------------------------------------


def _at(stamp: str) -> float:
    return datetime.fromisoformat(stamp).timestamp()


def iterations(record: dict[str, Any]) -> tuple[list[float], list[float]]:
    """Per iteration of an ``episode.json``: its wall time and that without its VLM calls [s]."""
    steps = record["steps"]
    walls, own = [], []
    for step, after in itertools.pairwise(steps):
        wall = _at(after["calls"][0]["started_at"]) - _at(step["calls"][0]["started_at"])
        walls.append(wall)
        own.append(wall - sum(call["latency_s"] for call in step["calls"]))
    return walls, own


def rgb_render_s(world: SimWorld, poses: list[np.ndarray]) -> float:
    """One RGB render of the wrist camera [s], the arm posed at each of ``poses`` (see the module docs)."""
    times = []
    for T in poses:
        world.pose_arm_for_drawing(T)
        world.observe(depth=False)  # warm
        one = []
        for _ in range(3):
            t0 = time.perf_counter()
            world.observe(depth=False)
            one.append(time.perf_counter() - t0)
        times.append(statistics.median(one))
    return float(np.mean(times))


@dataclass
class Run:
    """One ``apvlm run`` of a case: the process, its record and when its first request arrived."""

    child: Child
    record: dict[str, Any]
    first_request: float


def run_case(server: InstantServer, robot: str, space: str, repeats: int, folder: str) -> list[Run]:
    """``apvlm run`` against the server, ``repeats`` times, after building the case's world once
    in a process of its own (which fills the disk cache of compiled models, as any earlier run
    would)."""
    warm = "from apvlm.core.scene import load_scene; from apvlm.world.sim.world import SimWorld; "
    warm += f"SimWorld(load_scene({SCENE!r}), {robot!r}, seed={SEED}).close()"
    run_child([sys.executable, "-c", warm], child_env(), cwd=folder)
    out = Path(folder) / f"{robot}_{space}"
    args = [*apvlm_command(), "run", "--scene", SCENE, "--robot", robot, "--action-space", space]
    args += ["--vlm", f"openai:{MODEL}", "--seed", str(SEED), "--out", str(out), "--overwrite"]
    runs = []
    for _ in range(repeats):
        server.reset()
        child = run_child(args, child_env(server), cwd=folder)
        runs.append(Run(child, json.loads((out / "episode.json").read_text()), server.arrivals[0][0]))
    return runs


def run_figures(robot: str, runs: list[Run]) -> dict[str, Any]:
    """The ``runs`` figures of the module docs, the renders measured in this process now."""
    figures: dict[str, list[float]] = {k: [] for k in ("iteration", "framework", "render", "cold", "wall", "rss")}
    with SimWorld(load_scene(SCENE), robot, seed=SEED) as world:
        for run in runs:
            walls, own = iterations(run.record)
            poses = [Pose.model_validate(step["camera"]).matrix() for step in run.record["steps"][1:]]
            figures["iteration"].append(1e3 * float(np.mean(walls)))
            figures["framework"].append(1e3 * float(np.mean(own)))
            figures["render"].append(1e3 * rgb_render_s(world, poses))
            figures["cold"].append(run.first_request - run.child.started)
            figures["wall"].append(run.child.wall_s)
            figures["rss"].append(run.child.peak_rss_mib)
    steps = runs[0].record["steps"]
    ratio = [f / r for f, r in zip(figures["framework"], figures["render"], strict=True)]
    return {
        "iterations": len(steps) - 1,
        "vlm_calls": sum(len(step["calls"]) for step in steps),
        "refused_moves": sum("refused (" in a for step in steps for a in step["attempts"]),
        "iteration_ms": spread(figures["iteration"]),
        "framework_ms": spread(figures["framework"]),
        "rgb_render_ms": spread(figures["render"]),
        "framework_renders": spread(ratio, 2),
        "beyond_render_renders": spread([r - 1 for r in ratio], 2),
        "cold_start_s": spread(figures["cold"], 2),
        "wall_s": spread(figures["wall"], 2),
        "peak_rss_mib": spread(figures["rss"], 0),
    }


def measure_refusals(robot: str, per_kind: int, tries: int = 60) -> dict[str, Any]:
    """``move_camera`` to targets it refuses, from home (see the module docs)."""
    with SimWorld(load_scene(SCENE), robot, seed=SEED) as world:
        space = action_space("3Dx")
        grid = make_grid(space, world.markers.reference.T_base_marker)
        assert grid is not None
        candidates = candidate_actions(space, grid)
        order = np.random.default_rng(0).permutation(len(candidates))
        home = world.arm_joints
        times: dict[str, list[float]] = {"unreachable": [], "collision": []}
        for i in order[:tries]:
            T = candidates[i].camera_pose()
            if world.outside(T) is not None:
                continue
            t0 = time.perf_counter()
            motion = world.move_camera(T)
            took = time.perf_counter() - t0
            if motion.ok:
                world.set_arm_joints(home)
                continue
            kind = "unreachable" if motion.reason == "unreachable" else "collision"
            if len(times[kind]) < per_kind:
                times[kind].append(1e3 * took)
            if all(len(v) >= per_kind for v in times.values()):
                break
    return {
        kind: {"n": len(v), "median": round(statistics.median(v), 1), "max": round(max(v), 1)} if v else {"n": 0}
        for kind, v in times.items()
    }


def measure_help(repeats: int = 5) -> dict[str, float]:
    args = [*apvlm_command(), "--help"]
    env = child_env()
    run_child(args, env, cwd=".")  # warm the file cache
    return spread([1e3 * run_child(args, env, cwd=".").wall_s for _ in range(repeats)], 0)


def measure_sweep(workers: int, trials: int | None, folder: str) -> dict[str, Any]:
    """``apvlm eval --protocol table1 --vlm oracle`` in a fresh folder (see the module docs)."""
    out = Path(tempfile.mkdtemp(dir=folder))
    args = [*apvlm_command(), "eval", "--protocol", "table1", "--vlm", "oracle", "--workers", str(workers)]
    args += ["--no-progress", "--out", str(out)] + (["--trials", str(trials)] if trials else [])
    child = run_child(args, child_env(), cwd=folder, watch_workers=workers > 1)
    results = out / "results.jsonl"
    episodes = len(results.read_text().splitlines())
    to_last = results.stat().st_mtime - child.started_epoch
    shutil.rmtree(out)
    figures = {
        "workers": workers,
        "episodes": episodes,
        "to_last_result_s": round(to_last, 1),
        "wall_s": round(child.wall_s, 1),
        "episodes_per_min": round(60 * episodes / to_last, 1),
        "peak_rss_mib": round(child.peak_rss_mib),
    }
    if child.worker_peaks_mib:
        figures["worker_peak_rss_mib"] = round(max(child.worker_peaks_mib.values()))
    return figures


_T0 = time.perf_counter()


def log(what: str) -> None:
    print(f"framework.py: {time.perf_counter() - _T0:6.1f} s: {what}", file=sys.stderr)


def main() -> str:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="apvlm runs per case (default 5)")
    parser.add_argument("--refusals", type=int, default=5, help="refused targets of each kind (default 5)")
    parser.add_argument("--table1", action="store_true", help="also time the whole Table I protocol (2 workers)")
    parser.add_argument(
        "--only",
        nargs="+",
        choices=PARTS,
        default=list(PARTS),
        metavar="PART",
        help=f"measure these parts only (default all: {', '.join(PARTS)})",
    )
    args = parser.parse_args()
    report: dict[str, Any] = {
        "apvlm": str(Path(apvlm.__file__).parent),
        "bytecode_compiled": Path(importlib.util.cache_from_source(apvlm.__file__)).exists(),
        "cpus": os.cpu_count(),
        "load_average_at_start": [round(x, 2) for x in os.getloadavg()],
        "scene": SCENE,
        "seed": SEED,
        "repeats": args.repeats,
    }
    with tempfile.TemporaryDirectory(prefix="apvlm-bench-") as folder:
        if "runs" in args.only:
            server = InstantServer()
            try:  # every run before this process builds a world (see the module docs: peak_rss_mib)
                runs = {}
                for robot, space in CASES:
                    log(f"apvlm run {robot} {space}, {args.repeats} times")
                    runs[robot, space] = run_case(server, robot, space, args.repeats, folder)
            finally:
                server.close()
            log("renders at the runs' views")
            report["runs"] = {f"{robot} {space}": run_figures(robot, r) for (robot, space), r in runs.items()}
        if "refusals" in args.only:
            log("refused targets")
            report["refused_target_ms"] = {robot: measure_refusals(robot, args.refusals) for robot in ("panda", "ur5e")}
        if "help" in args.only:
            log("apvlm --help")
            report["help_ms"] = measure_help()
        if "sweep" in args.only:
            log("apvlm eval, 1 and 2 workers")
            one, two = (measure_sweep(w, 2, folder) for w in (1, 2))
            sweep: dict[str, Any] = {"protocol": "table1 --vlm oracle --trials 2", "workers_1": one, "workers_2": two}
            sweep["scaling_efficiency"] = round(two["episodes_per_min"] / (2 * one["episodes_per_min"]), 3)
            if args.table1:
                log("apvlm eval --protocol table1, 2 workers")
                sweep["table1_oracle"] = measure_sweep(2, None, folder)
            report["sweep"] = sweep
    report["load_average_at_end"] = [round(x, 2) for x in os.getloadavg()]
    return json.dumps(report, indent=2)


if __name__ == "__main__":
    print(main())

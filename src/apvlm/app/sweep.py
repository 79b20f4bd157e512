"""Sweeps: run jobs on a local process pool or a Ray cluster, resumably, reporting progress.

Every job is one episode written to ``<out>/episodes/<key>/`` and, once finished, one line of
``<out>/results.jsonl`` (the episode record without its per-step detail, plus ``key`` and
``episode_dir``). Rerunning with the same ``out`` runs only the jobs whose key is missing, so a
killed sweep loses only the episodes in flight and every episode ends up recorded exactly once.
A job's folder is apvlm's own: a rerun of a job missing from the results replaces whatever its
folder holds (an episode written but killed before its line, or any other file), and an episode
killed while being written leaves only a hidden ``.KEY.partial-*`` sibling, removed when the job
is written again.

The workers share the trials' reference views (:func:`~apvlm.episode.reference.shared_references`)
through ``<out>/.references/``, which lasts one run of the sweep, so that each trial's is derived
once whichever workers run its methods.

A job that raises (a bug, a missing key discovered late) or whose worker dies does not stop the
others: it is logged to ``<out>/errors.jsonl``, left out of the results, and tried again by the
next rerun. One sweep at a time may run on a folder (a lock file says so).

An episode that ended ``vlm_unavailable`` (its VLM calls kept failing in transport) is such a
failure too: it says nothing about the method, so it is not a result. Once
:data:`PROVIDER_DOWN_EPISODES` episodes in a row could not reach the VLM, the sweep starts no more
episodes, lets those in flight finish and reports the provider down; the episodes not started
are not recorded, and a rerun runs them. The sweep stops the same way at ``budget_usd``, and,
with a budget, as soon as a call had token counts that could not be true: its cost is unknown,
so the budget can no longer be kept (:attr:`SweepOutcome.budget_unenforceable`).

Ctrl-C (or SIGTERM, which the CLI turns into the same interruption) and any error drop the
queued episodes and end the running ones at once; pool workers also die with the sweep's
process when it is killed (:func:`_die_with_parent`), so no episode outlives it.
"""

from __future__ import annotations

import contextlib
import ctypes
import fcntl
import json
import multiprocessing
import multiprocessing.connection
import os
import re
import shutil
import signal
import socket
import sys
import threading
import traceback
from collections.abc import Callable, Generator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from apvlm.app.jobs import Job
from apvlm.core.errors import ConfigError
from apvlm.core.files import append_line
from apvlm.episode.limits import VLM_UNAVAILABLE, EpisodeLimits
from apvlm.episode.reference import shared_references
from apvlm.methods.registry import REGISTRY, Registry
from apvlm.records.results import RESULTS_FILE, ResultsFile, ResultsLine
from apvlm.vlm.errors import PreflightError
from apvlm.vlm.usage import unenforceable_budget

__all__ = [
    "PROVIDER_DOWN_EPISODES",
    "RAY_CONNECT_TIMEOUT_S",
    "REFERENCES_FOLDER",
    "SweepOutcome",
    "check_ray_address",
    "run_job",
    "run_sweep",
]


REFERENCES_FOLDER = ".references"
"""Where a sweep's workers share the trials' reference views, in the sweep folder, for one run."""


def run_job(
    job: Job,
    out: str,
    client_options: dict[str, Any] | None = None,
    *,
    registry: Registry = REGISTRY,
    limits: EpisodeLimits = EpisodeLimits(),
) -> ResultsLine:
    """Run one job with ``registry``'s method and return its results line (in a worker process or Ray task)."""
    from apvlm.app.run import RunOptions, run_one

    folder = Path(out) / "episodes" / job.key
    options = RunOptions(
        scene=job.scene,
        robot=job.robot,
        method=job.method,
        vlm=job.vlm,
        seed=job.seed,
        agent=job.agent_config(),
        out=folder,
        owned_folder=True,  # the job's own: whatever it holds (not in the results) is an unfinished run of it
        llm=job.llm,
        client_options=tuple(sorted((client_options or {}).items())),
        limits=limits,
    )
    with shared_references(Path(out) / REFERENCES_FOLDER):
        record = run_one(options, registry=registry).record  # the record as written: no second read of episode.json
    return ResultsLine.from_record(
        record, key=job.key, method=job.method, job=job.as_dict(), episode_dir=f"episodes/{job.key}"
    )


def _safe_run(
    job: Job, out: str, client_options: dict[str, Any] | None, registry: Registry, limits: EpisodeLimits
) -> dict[str, Any]:
    try:
        return {"ok": True, "record": run_job(job, out, client_options, registry=registry, limits=limits)}
    except Exception as error:
        return {
            "ok": False,
            "key": job.key,
            "job": job.as_dict(),
            "error": f"{type(error).__name__}: {error}".splitlines()[0][:500],
            "traceback": traceback.format_exc(limit=8),
            "vlm_unavailable": isinstance(error, PreflightError),  # the provider refused the episode's first request
        }


@dataclass
class SweepOutcome:
    """What a sweep did: how many jobs ran now, were done before, failed, or were skipped.

    Attributes:
        total: Episodes of the whole sweep.
        skipped_done: Episodes recorded before this run.
        finished: Episodes run and recorded now.
        failed: Episodes that ran but were not recorded (``errors.jsonl``; a rerun retries
            them), those that ended ``vlm_unavailable`` included.
        stopped_by_budget: ``budget_usd`` was reached with episodes not started.
        results: The results file.
        stopped_by_provider: :data:`PROVIDER_DOWN_EPISODES` episodes in a row could not reach
            the VLM, so no more were started.
        budget_unenforceable: ``budget_usd`` was given and calls of the episodes run now had
            token counts that could not be true (``usage_note``): their cost is unknown, so the
            budget could not be kept and no more episodes were started.
    """

    total: int
    skipped_done: int
    finished: int
    failed: int
    stopped_by_budget: bool
    results: Path
    stopped_by_provider: bool = False
    budget_unenforceable: bool = False


PROVIDER_DOWN_EPISODES = 2
"""Episodes in a row that could not reach the VLM after which a sweep starts no more.

An episode could not reach it when it ended ``vlm_unavailable`` (its own run of transport
failures, not model mistakes) or failed the check of its VLM before its first call
(:class:`~apvlm.vlm.errors.PreflightError`: unreachable, key rejected, model unknown). Two in a
row, with no episode recorded between them, say the provider is down rather than one request
was unlucky; running on would spend every remaining episode's retries for nothing.
"""


@dataclass(frozen=True)
class SweepProgress:
    """Where a sweep stands, reported after each recorded episode (the CLI draws it as a bar).

    Attributes:
        recorded: Episodes in the results file, done before included.
        total: Episodes of the whole sweep.
        successes: Successful episodes among the recorded ones.
        cost_usd: What the episodes run now have cost [USD].
    """

    recorded: int
    total: int
    successes: int
    cost_usd: float

    @property
    def success_rate(self) -> float:
        """The running success rate of the recorded episodes (0 before any)."""
        return self.successes / self.recorded if self.recorded else 0.0


def _local(
    jobs: list[Job],
    out: str,
    options: dict[str, Any] | None,
    registry: Registry,
    limits: EpisodeLimits,
    workers: int,
    should_stop: Callable[[], bool],
) -> Generator[dict[str, Any], None, None]:
    if workers <= 1:
        for job in jobs:
            if should_stop():
                return
            yield _safe_run(job, out, options, registry, limits)
        return
    # spawn: every worker starts clean and makes its own GL context (one renderer per worker),
    # and is a child of this process, so it can be told to die with it.
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(
        max_workers=workers, mp_context=context, initializer=_start_worker, initargs=(os.getpid(),)
    )
    try:
        yield from _pool_results(pool, jobs, out, options, registry, limits, workers, should_stop)
    except BaseException:  # Ctrl-C, SIGTERM, or the sweep closing this stream: no episode goes on without it
        _stop_workers(pool)
        raise
    pool.shutdown()


def _start_worker(parent_pid: int) -> None:
    """Pool initializer: one llvmpipe render thread per worker, and :func:`_die_with_parent`.

    Without a GPU, Mesa's llvmpipe renders with a thread per core by default; with a worker per
    core those threads compete, and a Table I sweep on 2 cores spent 22 % more CPU time (133 s
    against 104 s, the same results). A user's own ``LP_NUM_THREADS`` is kept. Set before the
    worker's first GL context, which reads it.
    """
    os.environ.setdefault("LP_NUM_THREADS", "1")
    _die_with_parent(parent_pid)


def _die_with_parent(parent_pid: int) -> None:
    """End this worker as soon as the sweep's process dies, ``kill -9`` included.

    On Linux the kernel sends the worker SIGKILL when its parent exits (``prctl(PR_SET_PDEATHSIG)``);
    elsewhere, or if that call fails, a thread waits for the parent's end of the pipe
    multiprocessing keeps to it to close. A worker would otherwise finish its episode, take the
    queued ones and keep sending VLM requests for minutes, and a rerun would run them again.
    """
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0:
            if os.getppid() != parent_pid:  # the parent died before the call
                os._exit(1)
            return
    parent = multiprocessing.parent_process()
    if parent is None:
        return

    def watch() -> None:
        multiprocessing.connection.wait([parent.sentinel])
        os._exit(1)

    threading.Thread(target=watch, name="apvlm-parent-watch", daemon=True).start()


_PR_SET_PDEATHSIG = 1
"""``prctl`` option: the signal a process gets when its parent dies (linux/prctl.h)."""


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Drop the queued episodes and end the running ones (a rerun runs them again)."""
    # the executor's own shutdown waits for running calls; its processes are the only handle on them
    workers = list((pool._processes or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in workers:
        process.terminate()
    for process in workers:
        process.join(timeout=5)


def _pool_results(
    pool: ProcessPoolExecutor,
    jobs: list[Job],
    out: str,
    options: dict[str, Any] | None,
    registry: Registry,
    limits: EpisodeLimits,
    workers: int,
    should_stop: Callable[[], bool],
) -> Generator[dict[str, Any], None, None]:
    pending: set[Future] = set()
    jobs_of: dict[Future, Job] = {}
    queue = list(jobs)
    while queue or pending:
        # no more episodes submitted than workers: the executor starts every call it has queued
        # for a worker, so one queued beyond them would still run after the sweep stopped
        while queue and len(pending) < workers and not should_stop():
            job = queue.pop(0)
            future = pool.submit(_safe_run, job, out, options, registry, limits)
            jobs_of[future] = job
            pending.add(future)
        if should_stop():
            queue.clear()
            pending = {f for f in pending if not f.cancel()}  # episodes not started yet are dropped
        if not pending:
            break
        finished, pending = wait(pending, return_when=FIRST_COMPLETED)
        for future in finished:
            try:
                yield future.result()
            except Exception as error:
                job = jobs_of[future]
                yield {
                    "ok": False,
                    "key": job.key,
                    "job": job.as_dict(),
                    "error": f"worker failed: {type(error).__name__}: {error}".splitlines()[0][:500],
                }
                if isinstance(error, BrokenProcessPool):
                    for other in pending:  # the whole pool is gone: the rest rerun next time
                        other_job = jobs_of[other]
                        yield {
                            "ok": False,
                            "key": other_job.key,
                            "job": other_job.as_dict(),
                            "error": "worker pool broke before this episode finished",
                        }
                    return


RAY_CONNECT_TIMEOUT_S = 5.0
"""How long ``--address HOST:PORT`` may take to accept a connection before the sweep gives up."""

_RAY_ADDRESS = re.compile(r"^(?:ray://)?(?P<host>\[[0-9A-Fa-f:]+\]|[A-Za-z0-9.-]+):(?P<port>[0-9]{1,5})$")


def check_ray_address(address: str | None, *, timeout_s: float = RAY_CONNECT_TIMEOUT_S) -> None:
    """Refuse a Ray address that is malformed or does not accept a connection within ``timeout_s``.

    ``None`` (start a local instance), ``auto`` and ``local`` are Ray's own and pass. Ray itself
    retries an unreachable cluster for minutes; this check fails in at most ``timeout_s``.

    Raises:
        ConfigError: One line naming the address and what is wrong with it.
    """
    if address is None or address in ("auto", "local"):
        return
    match = _RAY_ADDRESS.match(address)
    if match is None or not 0 < int(match["port"]) < 65536:
        raise ConfigError(f"--address {address!r} is not a Ray address; give HOST:PORT, ray://HOST:PORT, auto or local")
    host = match["host"].strip("[]")
    try:
        with socket.create_connection((host, int(match["port"])), timeout=timeout_s):
            pass
    except OSError as error:
        reason = "no answer" if isinstance(error, TimeoutError) else (error.strerror or type(error).__name__)
        raise ConfigError(
            f"cannot reach the Ray cluster at {address} ({reason} within {timeout_s:g} s); is it running?"
        ) from None


def _ray(
    jobs: list[Job],
    out: str,
    options: dict[str, Any] | None,
    registry: Registry,
    limits: EpisodeLimits,
    workers: int,
    address: str | None,
    should_stop: Callable[[], bool],
) -> Generator[dict[str, Any], None, None]:
    try:
        import ray
    except ImportError:
        raise ConfigError("the ray executor needs Ray: pip install 'apvlm[ray]'") from None
    started_here = not ray.is_initialized()
    if started_here:
        # a cluster's size is its own; locally Ray gets one CPU per worker
        ray.init(
            address=address, num_cpus=None if address else max(1, workers), include_dashboard=False, log_to_driver=False
        )
    remote = ray.remote(num_cpus=1)(_safe_run)
    pending: list[ray.ObjectRef | ray.ObjectRefGenerator] = []  # what ray.wait hands back
    try:
        queue = list(jobs)
        jobs_of = {}
        while queue or pending:
            # no more tasks submitted than workers, as on the pool: a queued task cannot be taken
            # back without ray.cancel, which would also interrupt a running (paid) episode
            while queue and len(pending) < max(1, workers) and not should_stop():
                job = queue.pop(0)
                ref = remote.remote(job, out, options, registry, limits)
                jobs_of[ref] = job
                pending.append(ref)
            if should_stop():
                queue.clear()  # the episodes in flight finish and are recorded
            if not pending:
                break
            finished, pending = ray.wait(pending, num_returns=1)
            for ref in finished:
                try:
                    yield ray.get(ref)
                except Exception as error:
                    job = jobs_of[ref]
                    yield {
                        "ok": False,
                        "key": job.key,
                        "job": job.as_dict(),
                        "error": f"ray task failed: {type(error).__name__}".splitlines()[0],
                    }
    except BaseException:  # Ctrl-C, SIGTERM, or the sweep closing this stream: end the running tasks too
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started_here:
            ray.shutdown()


def _usd(amount: float) -> str:
    """Dollars to the cent, or to the hundred-millionth below a cent (a test budget of $0.00001)."""
    return f"${amount:.2f}" if amount == 0 or abs(amount) >= 0.01 else f"${amount:.8f}".rstrip("0")


def run_sweep(
    jobs: list[Job],
    out: str | Path,
    *,
    workers: int = 1,
    executor: str = "local",
    address: str | None = None,
    client_options: dict[str, Any] | None = None,
    limits: EpisodeLimits = EpisodeLimits(),
    budget_usd: float | None = None,
    registry: Registry = REGISTRY,
    on_progress: Callable[[SweepProgress], None] = lambda progress: None,
    log: Callable[[str], None] = lambda line: None,
) -> SweepOutcome:
    """Run the jobs not yet recorded in ``out``; see the module docs.

    Args:
        jobs: The whole sweep (done ones are skipped).
        out: The sweep folder.
        workers: Parallel episodes: pool processes, or Ray tasks in flight (a local Ray instance gets
            this many CPUs).
        executor: ``local`` or ``ray``.
        address: Ray cluster address (``auto``, ``ray://host:10001``); None starts a local instance.
            Episode folders are written by the workers, so on a cluster ``out`` must be a path
            every node sees (a shared file system).
        client_options: Extra arguments for every episode's VLM client (``make_client``).
        limits: Every episode's deadline and the VLM transport failures in a row that end it.
        budget_usd: Stop submitting new episodes once the sweep's new episodes cost this much.
        registry: Where the jobs' methods are looked up (the one the sweep file was validated with).
        on_progress: Called with the sweep's progress before the first episode and after each
            recorded one (the CLI draws its progress bar from it).
        log: Where one-line messages go (the CLI prints them).
    """
    if executor not in ("local", "ray"):
        raise ConfigError(f"unknown executor {executor!r}; choose 'local' or 'ray'")
    if executor == "ray":
        check_ray_address(address)  # before the folder is locked: Ray would retry an unreachable one for minutes
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigError(f"cannot use {out} as the sweep folder: {error.strerror}") from None
    lock = open(out / ".lock", "w")  # noqa: SIM115 - held for the whole sweep
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        lock.close()
        raise ConfigError(f"another apvlm eval is running on {out}; wait for it or use another --out") from None
    shutil.rmtree(out / REFERENCES_FOLDER, ignore_errors=True)  # a killed run's, perhaps by other code
    try:
        return _run_locked(
            jobs,
            out,
            workers=workers,
            executor=executor,
            address=address,
            client_options=client_options,
            limits=limits,
            budget_usd=budget_usd,
            registry=registry,
            on_progress=on_progress,
            log=log,
        )
    finally:
        shutil.rmtree(out / REFERENCES_FOLDER, ignore_errors=True)
        lock.close()


def _run_locked(
    jobs: list[Job],
    out: Path,
    *,
    workers: int,
    executor: str,
    address: str | None,
    client_options: dict[str, Any] | None,
    limits: EpisodeLimits,
    budget_usd: float | None,
    registry: Registry,
    on_progress: Callable[[SweepProgress], None],
    log: Callable[[str], None],
) -> SweepOutcome:
    results = ResultsFile(out / RESULTS_FILE)
    for reason in results.repair():
        log(f"warning: dropped {results.path} {reason}; kept in {results.dropped_path}; an episode it held runs again")
    keys = [j.key for j in jobs]
    if len(set(keys)) != len(keys):
        raise ConfigError("the sweep lists the same episode twice")
    done_records = [r for r in results.load() if r.key in set(keys)]
    done = {r.key for r in done_records}
    todo = [j for j in jobs if j.key not in done]
    if done:
        log(f"{len(done)} of {len(jobs)} episodes already in {results.path}; running the other {len(todo)}")
    successes = sum(1 for r in done_records if r.success)
    spent = 0.0
    implausible = 0  # calls whose token counts could not be true: their cost is unknown
    on_progress(SweepProgress(len(done), len(jobs), successes, spent))
    unavailable_in_a_row = 0

    def over_budget() -> bool:
        return budget_usd is not None and spent >= budget_usd

    def unenforceable() -> bool:
        return budget_usd is not None and implausible > 0

    def provider_down() -> bool:
        return unavailable_in_a_row >= PROVIDER_DOWN_EPISODES

    def should_stop() -> bool:
        return over_budget() or unenforceable() or provider_down()

    finished = failed = 0
    stream = (
        _local(todo, str(out), client_options, registry, limits, workers, should_stop)
        if executor == "local"
        else _ray(todo, str(out), client_options, registry, limits, workers, address, should_stop)
    )
    errors = out / "errors.jsonl"
    cache_failures_told = False
    with contextlib.closing(stream):  # on Ctrl-C or SIGTERM here, the stream ends its workers at once
        for item in stream:
            if item["ok"] and item["record"].termination == VLM_UNAVAILABLE:
                line = item["record"]
                spent += line.metrics.cost_usd
                implausible += line.metrics.implausible_usage_calls
                item = {
                    "ok": False,
                    "key": line.key,
                    "job": line.job,
                    "error": f"the VLM was unavailable (the episode ended {VLM_UNAVAILABLE}); not recorded",
                    "vlm_unavailable": True,
                }
            if item.get("vlm_unavailable"):
                unavailable_in_a_row += 1
            if item["ok"]:
                line = item["record"]
                results.append(line)
                if line.metrics.cache_write_errors and not cache_failures_told:
                    cache_failures_told = True  # once: a full disk would say it for every episode
                    log(
                        f"episode {line.key}: {line.metrics.cache_write_errors} repl(ies) could not be stored in "
                        "the cache (see cache_error in its calls.jsonl); the calls kept their replies, tokens and "
                        "cost. Later episodes' cache failures are counted in their metrics, not told"
                    )
                spent += line.metrics.cost_usd
                implausible += line.metrics.implausible_usage_calls
                finished += 1
                successes += bool(line.success)
                unavailable_in_a_row = 0
                on_progress(SweepProgress(len(done) + finished, len(jobs), successes, spent))
            else:
                failed += 1
                append_line(
                    errors,
                    json.dumps({**item, "at": datetime.now(UTC).isoformat()}, separators=(",", ":"), sort_keys=True),
                )
                log(f"episode {item['key']} failed: {item['error']}")
    not_run = len(todo) - finished - failed
    if provider_down():
        log(
            f"the VLM provider is unavailable: {unavailable_in_a_row} episodes in a row could not reach it; "
            f"stopped with {not_run} episode(s) not started; rerun the same command when it is back"
        )
    elif unenforceable():
        rest = (
            f"stopped with {not_run} episode(s) not started; to run them anyway, rerun without --budget-usd"
            if not_run
            else "every episode had already started"
        )
        log(f"{unenforceable_budget(implausible)}; {rest}")
    elif budget_usd is not None and over_budget() and not_run:
        log(
            f"budget of {_usd(budget_usd)} reached ({_usd(spent)} spent): stopped with "
            f"{not_run} episode(s) not run; rerun with a larger --budget-usd to continue"
        )
    return SweepOutcome(
        len(jobs),
        len(done),
        finished,
        failed,
        stopped_by_budget=over_budget() and not_run > 0 and not provider_down() and not unenforceable(),
        results=results.path,
        stopped_by_provider=provider_down(),
        budget_unenforceable=unenforceable() and not provider_down(),
    )

"""Fixtures for the real drivers and cameras: free loopback addresses, the servers the drivers
talk to, and one simulated world whose renders the fake devices show.

franky-sim (MuJoCo, a 1 kHz loop taking about a quarter of a core) runs once per session, as a
subprocess bound to a loopback address of its own; nothing leaves loopback.
"""

from __future__ import annotations

import _thread
import contextlib
import ctypes
import os
import random
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from apvlm.core.scene import load_scene
from apvlm.perception.camera import Intrinsics
from apvlm.world.sim.world import SimWorld

FRANKA_PORTS = (1337, 1338)  # libfranka's robot and gripper command ports


def free_loopback_address(ports: tuple[int, ...] = FRANKA_PORTS) -> str:
    """A 127.x.y.z address (not 127.0.0.1) where nothing listens on ``ports``."""
    rng = random.Random(os.getpid() ^ time.monotonic_ns())
    for _ in range(100):
        host = f"127.{rng.randrange(1, 255)}.{rng.randrange(0, 256)}.{rng.randrange(1, 255)}"
        try:
            for port in ports:
                with socket.socket() as probe:
                    probe.bind((host, port))
        except OSError:
            continue
        return host
    raise RuntimeError("no free loopback address found")


@pytest.fixture(scope="session")
def franky_sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The address of a running ``franky-sim --simulator mujoco`` (one FR3), stopped after the session."""
    pytest.importorskip("franky", reason="franky is not installed (pip install 'apvlm[franka]')")
    pytest.importorskip("franky_sim", reason="franky-sim is not installed (pip install 'apvlm[franka]')")
    host = free_loopback_address()
    log = tmp_path_factory.mktemp("franky_sim") / "franky_sim.log"
    with log.open("w") as out:
        # the default simulator ("auto") tries Genesis first; MuJoCo is the one installed
        process = subprocess.Popen(
            [sys.executable, "-m", "franky_sim.run_server", "--simulator", "mujoco", "--hostname", host],
            stdout=out,
            stderr=subprocess.STDOUT,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
            preexec_fn=_end_with_parent if sys.platform == "linux" else None,
        )
    try:
        _wait_for(log, f"using '{host}'", process, timeout=60.0)
        yield host
    finally:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def _end_with_parent() -> None:
    """In the server's process before it starts: SIGTERM when the test session's process ends, so
    that a killed pytest leaves no simulator spinning its 1 kHz loop (Linux's PR_SET_PDEATHSIG)."""
    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # 1: PR_SET_PDEATHSIG


def _wait_for(log: Path, line: str, process: subprocess.Popen, *, timeout: float) -> None:
    """Wait until the server has bound its sockets (it then prints the address to connect to)."""
    deadline = time.monotonic() + timeout
    while line not in log.read_text():
        if process.poll() is not None:
            pytest.fail(f"franky-sim exited with {process.returncode}: {log.read_text()[-2000:]}")
        if time.monotonic() > deadline:
            pytest.fail(f"franky-sim did not start within {timeout} s: {log.read_text()[-2000:]}")
        time.sleep(0.05)


@pytest.fixture
def press_ctrl_c() -> Iterator[Callable[[], None]]:
    """What Ctrl-C does to this process, callable from any thread (``_thread.interrupt_main``).

    For the test's duration SIGINT raises KeyboardInterrupt, as in a terminal's foreground job: a
    non-interactive shell starts a background job with SIGINT ignored, Python then leaves it
    ignored, and ``interrupt_main`` does nothing at all.
    """
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield _thread.interrupt_main
    signal.signal(signal.SIGINT, previous)


@pytest.fixture
def free_loopback() -> str:
    """A loopback address where nothing listens on the Franka's ports."""
    return free_loopback_address()


@pytest.fixture
def franka_of_server_version():
    """``with franka_of_server_version(5) as host:`` a fake control box refusing libfranka (see below)."""
    return _franka_of_server_version


@contextlib.contextmanager
def _franka_of_server_version(server_version: int) -> Iterator[str]:
    """A loopback Franka control box that refuses every libfranka: it runs ``server_version``.

    It answers libfranka's connect command (header: command, id, size as uint32; payload: the
    client's version, its UDP port as uint16) with ``kIncompatibleLibraryVersion`` and its own
    version (status uint8, version uint16, padding), as a robot on older firmware does.
    """
    host = free_loopback_address()
    server = socket.create_server((host, FRANKA_PORTS[0]))
    server.settimeout(0.1)
    done = threading.Event()

    def serve() -> None:
        while not done.is_set():
            try:
                client, _ = server.accept()
            except TimeoutError:
                continue
            with client, contextlib.suppress(OSError):
                client.settimeout(2.0)
                request = b""
                while len(request) < 16:
                    chunk = client.recv(16 - len(request))
                    if not chunk:
                        break
                    request += chunk
                if len(request) < 16:
                    continue
                _, command_id, _ = struct.unpack("<III", request[:12])
                client.sendall(struct.pack("<III", 0, command_id, 20) + struct.pack("<BH5x", 1, server_version))
                client.recv(1)  # until the client hangs up

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield host
    finally:
        done.set()
        thread.join(timeout=2)
        server.close()


@dataclass(frozen=True)
class Rendered:
    """The sim's wrist-camera view at home: what the recorded RealSense and the video file show."""

    intrinsics: Intrinsics
    rgb: np.ndarray
    depth: np.ndarray


@pytest.fixture(scope="package")
def sim_world():
    world = SimWorld(load_scene("mug_inclined"), "panda")
    yield world
    world.close()


@pytest.fixture(scope="package")
def rendered(sim_world) -> Rendered:
    observation = sim_world.observe(depth=True)
    assert observation.depth is not None
    rgb, depth = observation.rgb.copy(), observation.depth.copy()
    rgb.flags.writeable = depth.flags.writeable = False
    return Rendered(intrinsics=sim_world.intrinsics, rgb=rgb, depth=depth)

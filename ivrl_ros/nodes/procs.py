"""Starting, stopping and isolating node processes (used by ``team``, the tests and the bench).

Each node runs in its own process group (``start_new_session``) so a signal reaches the node and
anything it spawned; the ROS wheels' bootstrapper re-``exec``s the interpreter once at start-up,
which keeps the pid, so the group id stays valid.
"""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

from ivrl_ros.nodes.dds_profile import use_project_profile


def unique_domain_id(seed: int | None = None) -> int:
    """A ROS_DOMAIN_ID in 1..100 derived from the pid, so parallel runs do not cross-talk."""
    return 1 + ((os.getpid() if seed is None else seed) % 100)


_CLAIMED: dict[int, object] = {}  # domain id -> its open, locked claim file


def claim_domain_id(start: int | None = None) -> int:
    """A ROS_DOMAIN_ID in 1..100 that no other process on this machine holds: the first free
    one from the pid-derived id on, claimed by an exclusive ``flock`` on a file per id in the
    temp dir, held until :func:`release_domain_id` or this process exits (a crash releases it).
    Parallel runs that only derive ids from their pids can draw the same one and cross-talk."""
    base = os.getpid() if start is None else start
    folder = Path(tempfile.gettempdir()) / "ivrl_ros_domains"
    folder.mkdir(exist_ok=True)
    for k in range(100):
        domain = 1 + (base + k) % 100
        if domain in _CLAIMED:
            continue
        f = open(folder / f"{domain}.lock", "w")  # held open: the lock is the claim
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.close()
            continue
        _CLAIMED[domain] = f
        return domain
    raise RuntimeError("every ROS domain id 1..100 is claimed by a process on this machine")


def release_domain_id(domain: int) -> None:
    """Give a :func:`claim_domain_id` claim back (nothing if this process does not hold it)."""
    f = _CLAIMED.pop(domain, None)
    if f is not None:
        f.close()


def ros_env(domain_id: int | None = None, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment for node processes: loopback-only discovery, optional domain id, the
    project's Fast DDS profile (``dds_profile``)."""
    env = dict(os.environ if base is None else base)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the range above replaces it
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("PYTHONUNBUFFERED", "1")
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    return dict(use_project_profile(env))


def module_cmd(module: str, *args: str) -> list[str]:
    """``python -m ivrl_ros.nodes.<module> args...`` with this interpreter."""
    return [sys.executable, "-m", f"ivrl_ros.nodes.{module}", *args]


def spawn(
    cmd: Sequence[str], env: Mapping[str, str], log: Path | None = None, cwd: str | None = None
) -> subprocess.Popen:
    """Start ``cmd`` in a new process group, output appended to ``log`` (or discarded)."""
    out = open(log, "ab") if log is not None else subprocess.DEVNULL
    try:
        return subprocess.Popen(
            list(cmd),
            env=dict(env),
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            cwd=cwd,
        )
    finally:
        if log is not None:
            out.close()


def signal_group(proc: subprocess.Popen, sig: int) -> None:
    try:
        os.killpg(proc.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def stop(procs: Sequence[subprocess.Popen], timeout: float = 5.0) -> list[int | None]:
    """SIGINT each process group, wait up to ``timeout`` s, then SIGKILL what is left."""
    for p in procs:
        if p.poll() is None:
            signal_group(p, signal.SIGINT)
    deadline = time.monotonic() + timeout
    for p in procs:
        try:
            p.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
    for p in procs:
        if p.poll() is None:
            signal_group(p, signal.SIGKILL)
            try:
                p.wait(2.0)
            except subprocess.TimeoutExpired:
                pass
        else:
            signal_group(p, signal.SIGKILL)  # leftovers of the group, if any
    return [p.returncode for p in procs]


class NodeGroup:
    """Named node processes sharing one environment, each logging to ``<log_dir>/<name>.log``."""

    def __init__(self, env: Mapping[str, str], log_dir: Path, cwd: str | None = None):
        self.env, self.log_dir, self.cwd = dict(env), Path(log_dir), cwd
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.procs: dict[str, subprocess.Popen] = {}

    def start(self, name: str, module: str, *args: str) -> subprocess.Popen:
        p = spawn(module_cmd(module, *args), self.env, self.log_dir / f"{name}.log", self.cwd)
        self.procs[name] = p
        return p

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        p = self.procs.pop(name)
        signal_group(p, sig)
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            signal_group(p, signal.SIGKILL)
            p.wait(5)

    def log(self, name: str) -> str:
        f = self.log_dir / f"{name}.log"
        return f.read_text(errors="replace") if f.exists() else ""

    def stop_all(self, timeout: float = 5.0) -> None:
        stop(list(self.procs.values()), timeout)
        self.procs.clear()

"""A throwaway local Ray head for tests (``ray start --head`` on 127.0.0.1, stopped after).

Only this head's processes are stopped: ``ray stop`` would end every Ray instance on the machine
(a researcher's cluster, a campaign's local instances), so the head's own processes are found by
its private temp folder in their command lines."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def local_ray_head(num_cpus: int = 2):
    """-> (address 'host:port', env for subprocesses); the head is stopped on exit."""
    ray_cli = shutil.which("ray") or str(Path(sys.executable).with_name("ray"))
    tmp = Path(tempfile.mkdtemp(prefix="ivrl_ray_", dir="/tmp"))  # Ray's socket paths: keep short
    # a throwaway loopback cluster: no usage stats, no token authentication (a token file left in
    # ~/.ray by another Ray instance made the drivers' connections fail)
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", RAY_AUTH_MODE="disabled")
    port = _free_port()
    # its own process group: the head's daemons (some without the temp folder in their command
    # line, e.g. the client server and agents) keep it after `ray start` exits
    start = subprocess.Popen(
        [
            ray_cli,
            "start",
            "--head",
            "--node-ip-address=127.0.0.1",
            f"--port={port}",
            f"--num-cpus={num_cpus}",
            "--include-dashboard=false",
            f"--temp-dir={tmp / 'r'}",
            "--disable-usage-stats",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        output, _ = start.communicate(timeout=180)
        if start.returncode != 0:
            raise RuntimeError(f"ray start failed: {output}")
        yield f"127.0.0.1:{port}", env
    finally:
        _stop_processes_of(tmp, start.pid)
        shutil.rmtree(tmp, ignore_errors=True)


def _processes_of(folder: Path, group: int) -> list[int]:
    """PIDs in process group ``group`` or whose command line names ``folder`` (the head's
    gcs_server, raylet, log monitor, client server, agents)."""
    mark = str(folder).encode()
    pids = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit() and int(proc.name) != os.getpid():
            try:
                if os.getpgid(int(proc.name)) == group or mark in (proc / "cmdline").read_bytes():
                    pids.append(int(proc.name))
            except OSError:
                pass
    return pids


def _stop_processes_of(folder: Path, group: int, grace_s: float = 10.0) -> None:
    """SIGTERM this head's processes, SIGKILL what is left after ``grace_s``; its workers exit
    with their raylet."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        pids = _processes_of(folder, group)
        for pid in pids:
            with contextlib.suppress(OSError):
                os.kill(pid, sig)
        deadline = time.monotonic() + grace_s
        while pids and time.monotonic() < deadline:
            pids = [p for p in pids if Path(f"/proc/{p}").exists() and not _zombie(p)]
            time.sleep(0.1)
        if not pids:
            return


def _zombie(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] == "Z"
    except OSError:
        return True

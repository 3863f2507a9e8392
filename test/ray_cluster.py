"""A throwaway local Ray head for tests (``ray start --head`` on 127.0.0.1, stopped after)."""
from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import sys
import tempfile
from pathlib import Path


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def local_ray_head(num_cpus: int = 2):
    """-> (address 'host:port', env for subprocesses); the head is stopped on exit."""
    ray_cli = shutil.which("ray") or str(Path(sys.executable).with_name("ray"))
    tmp = Path(tempfile.mkdtemp(prefix="ivrl_ray_", dir="/tmp"))   # Ray's socket paths: keep short
    # a throwaway loopback cluster: no usage stats, no token authentication (a token file left in
    # ~/.ray by another Ray instance made the drivers' connections fail)
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", RAY_AUTH_MODE="disabled")
    port = _free_port()
    start = subprocess.run([ray_cli, "start", "--head", "--node-ip-address=127.0.0.1",
                            f"--port={port}", f"--num-cpus={num_cpus}", "--include-dashboard=false",
                            f"--temp-dir={tmp / 'r'}", "--disable-usage-stats"],
                           env=env, capture_output=True, text=True, timeout=180)
    try:
        if start.returncode != 0:
            raise RuntimeError(f"ray start failed: {start.stdout}{start.stderr}")
        yield f"127.0.0.1:{port}", env
    finally:
        subprocess.run([ray_cli, "stop", "--force"], env=env, capture_output=True, timeout=120)
        shutil.rmtree(tmp, ignore_errors=True)

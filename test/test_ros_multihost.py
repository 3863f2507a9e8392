"""The team across hosts: arena, robots and trainer on three Linux network namespaces joined by a
bridge (each its own IP; DDS over UDP only, no shared memory), with multicast discovery, and on a
switch that drops multicast with a unicast peer list (ROS_STATIC_PEERS: every host's address). Episodes are assembled by the trainer
on one host from robots on another and the robots load the new policy versions it publishes.
Skips, with the reason, where network namespaces cannot be created (not root, no `ip`)."""

from __future__ import annotations

import os
import subprocess
import time

import pytest
from netns_lab import REPO, NetnsLab, netns_unavailable, node_env

import sim
from ivrl_ros.learning import checkpoint as ckpt
from ivrl_ros.nodes import procs

pytestmark = pytest.mark.timeout(420)
SCENARIO = "homogeneous_long_range"
NAMES = sim.make_env(SCENARIO).get_env_info()["agent_names"]


@pytest.mark.parametrize("variant", ["multicast", "unicast_peers"])
@pytest.mark.slow
def test_team_across_three_hosts(tmp_path, variant):
    reason = netns_unavailable()
    if reason:
        pytest.skip(reason)
    lab = NetnsLab(
        ["arena", "robots", "trainer"],
        net=1 if variant == "multicast" else 2,
        multicast=variant == "multicast",
    )
    domain = procs.unique_domain_id(os.getpid() + (31 if variant == "multicast" else 37))
    env = (
        node_env(domain, "SUBNET", [])
        if variant == "multicast"
        else node_env(domain, "SUBNET", list(lab.ip.values()))
    )
    started: dict[str, subprocess.Popen] = {}
    logs = tmp_path / "logs"
    logs.mkdir()
    ckpt_path = tmp_path / "checkpoint.pt"

    def start(name: str, host: str, module: str, *args: str) -> None:
        cmd = lab.exec_prefix(host) + procs.module_cmd(module, "--ros-args", *args)
        started[name] = procs.spawn(cmd, env, logs / f"{name}.log", cwd=str(REPO))

    try:
        start(
            "trainer",
            "trainer",
            "central_trainer",
            "-p",
            f"scenario:={SCENARIO}",
            "-p",
            "algorithm:=vdac_mix",
            "-p",
            "batch_episodes:=2",
            "-p",
            "max_policy_lag:=1",
            "-p",
            f"checkpoint_path:={ckpt_path}",
        )
        for r in NAMES:
            start(r, "robots", "agent_node", "-r", f"__ns:=/{r}", "-p", "seed:=1")
        start(
            "arena",
            "arena",
            "arena_node",
            "-p",
            f"scenario:={SCENARIO}",
            "-p",
            "wait_for_trainer:=true",
            "-p",
            "wait_for_agents:=60.0",
            "-p",
            "viz_every:=0",
        )
        deadline = time.monotonic() + 300
        version = 0
        while time.monotonic() < deadline and version < 3:
            dead = {n: p.returncode for n, p in started.items() if p.poll() is not None}
            assert not dead, (dead, {n: (logs / f"{n}.log").read_text()[-2000:] for n in dead})
            if ckpt_path.exists():
                try:
                    version = int(ckpt.load_checkpoint(ckpt_path)["policy_version"])
                except ckpt.CheckpointError:
                    pass  # being replaced right now
            time.sleep(0.5)  # polling files, not synchronising DDS
        trainer_log = (logs / "trainer.log").read_text()
        assert version >= 3, trainer_log[-3000:]
        assert "update 3: policy version 3" in trainer_log
        # the robots (another host) act with the trainer's new versions
        swapped = [
            r for r in NAMES if "hot-swapped to policy version" in (logs / f"{r}.log").read_text()
        ]
        assert swapped == NAMES, {r: (logs / f"{r}.log").read_text()[-1500:] for r in NAMES}
    finally:
        procs.stop(list(started.values()))
        lab.close()

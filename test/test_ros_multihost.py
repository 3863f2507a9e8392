"""The team across hosts: arena, robots and trainer on three Linux network namespaces joined by a
bridge (each its own IP; DDS over UDP only, no shared memory), with multicast discovery, and on a
switch that drops multicast with a unicast peer list (ROS_STATIC_PEERS: every host's address). Episodes are assembled by the trainer
on one host from robots on another and the robots load the new policy versions it publishes.
Skips, with the reason, where network namespaces cannot be created (not root, no `ip`)."""
from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

import sim
from ivrl_ros.learning import checkpoint as ckpt
from ivrl_ros.nodes import procs

pytestmark = pytest.mark.timeout(420)
SCENARIO = "homogeneous_long_range"
NAMES = sim.make_env(SCENARIO).get_env_info()["agent_names"]
REPO = Path(__file__).resolve().parents[1]
SUBNET = "10.213.{}.{}"


def sh(*cmd: str) -> None:
    subprocess.run(cmd, check=True, capture_output=True, timeout=30)


class NetnsLab:
    """A switch namespace with a bridge and one namespace per host, each on a veth pair."""

    def __init__(self, hosts: list[str], net: int, multicast: bool):
        tag = f"{os.getpid() % 10000}"
        self.switch = f"ivrl{tag}sw"
        self.ns = {h: f"ivrl{tag}{h}" for h in hosts}
        self.ip = {h: SUBNET.format(net, i + 1) for i, h in enumerate(hosts)}
        sh("ip", "netns", "add", self.switch)
        try:
            sh("ip", "-n", self.switch, "link", "add", "br0", "type", "bridge")
            sh("ip", "-n", self.switch, "link", "set", "br0", "up")
            for i, (h, ns) in enumerate(self.ns.items()):
                sh("ip", "netns", "add", ns)
                sh("ip", "link", "add", f"ivrl{tag}p{i}", "type", "veth", "peer", "name", f"ivrl{tag}q{i}")
                sh("ip", "link", "set", f"ivrl{tag}p{i}", "netns", ns)
                sh("ip", "link", "set", f"ivrl{tag}q{i}", "netns", self.switch)
                sh("ip", "-n", self.switch, "link", "set", f"ivrl{tag}q{i}", "master", "br0", "up")
                sh("ip", "-n", ns, "link", "set", f"ivrl{tag}p{i}", "name", "eth0")
                sh("ip", "-n", ns, "addr", "add", f"{self.ip[h]}/24", "dev", "eth0")
                sh("ip", "-n", ns, "link", "set", "eth0", "up")
                sh("ip", "-n", ns, "link", "set", "lo", "up")
                if multicast:
                    sh("ip", "-n", ns, "route", "add", "224.0.0.0/4", "dev", "eth0")
                else:   # the switch drops multicast (like many Wi-Fi and robot networks)
                    sh("ip", "-n", self.switch, "link", "set", f"ivrl{tag}q{i}", "type",
                       "bridge_slave", "mcast_flood", "off")
        except BaseException:
            self.close()
            raise

    def exec_prefix(self, host: str) -> list[str]:
        return ["ip", "netns", "exec", self.ns[host]]

    def close(self) -> None:
        for ns in [*self.ns.values(), self.switch]:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=30)


def netns_unavailable() -> str | None:
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2)"
    probe = f"ivrlprobe{os.getpid() % 10000}"
    r = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True, timeout=30)
    if r.returncode != 0:
        return f"cannot create network namespaces here: {r.stderr.strip() or r.returncode}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True, timeout=30)
    return None


def node_env(domain: int, discovery: str, peers: list[str]) -> dict[str, str]:
    env = procs.ros_env(domain)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"        # real network traffic, no shared memory
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery
    if peers:
        env["ROS_STATIC_PEERS"] = ";".join(peers)
    else:
        env.pop("ROS_STATIC_PEERS", None)
    return env


@pytest.mark.parametrize("variant", ["multicast", "unicast_peers"])
def test_team_across_three_hosts(tmp_path, variant):
    reason = netns_unavailable()
    if reason:
        pytest.skip(reason)
    lab = NetnsLab(["arena", "robots", "trainer"], net=1 if variant == "multicast" else 2,
                   multicast=variant == "multicast")
    domain = procs.unique_domain_id(os.getpid() + (31 if variant == "multicast" else 37))
    env = (node_env(domain, "SUBNET", []) if variant == "multicast"
           else node_env(domain, "SUBNET", list(lab.ip.values())))
    started: dict[str, subprocess.Popen] = {}
    logs = tmp_path / "logs"
    logs.mkdir()
    ckpt_path = tmp_path / "checkpoint.pt"

    def start(name: str, host: str, module: str, *args: str) -> None:
        cmd = lab.exec_prefix(host) + procs.module_cmd(module, "--ros-args", *args)
        started[name] = procs.spawn(cmd, env, logs / f"{name}.log", cwd=str(REPO))

    try:
        start("trainer", "trainer", "central_trainer", "-p", f"scenario:={SCENARIO}",
              "-p", "algorithm:=vdac_mix", "-p", "batch_episodes:=2", "-p", "max_policy_lag:=1",
              "-p", f"checkpoint_path:={ckpt_path}")
        for r in NAMES:
            start(r, "robots", "agent_node", "-r", f"__ns:=/{r}", "-p", "seed:=1")
        start("arena", "arena", "arena_node", "-p", f"scenario:={SCENARIO}",
              "-p", "wait_for_trainer:=true", "-p", "wait_for_agents:=60.0", "-p", "viz_every:=0")
        deadline = time.monotonic() + 300
        version = 0
        while time.monotonic() < deadline and version < 3:
            dead = {n: p.returncode for n, p in started.items() if p.poll() is not None}
            assert not dead, (dead, {n: (logs / f"{n}.log").read_text()[-2000:] for n in dead})
            if ckpt_path.exists():
                try:
                    version = int(ckpt.load_checkpoint(ckpt_path)["policy_version"])
                except ckpt.CheckpointError:
                    pass                                   # being replaced right now
            time.sleep(0.5)                                # polling files, not synchronising DDS
        trainer_log = (logs / "trainer.log").read_text()
        assert version >= 3, trainer_log[-3000:]
        assert "update 3: policy version 3" in trainer_log
        # the robots (another host) act with the trainer's new versions
        swapped = [r for r in NAMES if "hot-swapped to policy version" in (logs / f"{r}.log").read_text()]
        assert swapped == NAMES, {r: (logs / f"{r}.log").read_text()[-1500:] for r in NAMES}
    finally:
        procs.stop(list(started.values()))
        lab.close()

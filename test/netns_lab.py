"""Test hosts as Linux network namespaces: a switch namespace with a bridge and one namespace per
host on a veth pair, each with its own address in 10.213.<net>.0/24 (nothing outside them is
ever addressed). Used by test_ros_multihost.py and bench/multihost.py; needs root and `ip`."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from ivrl_ros.nodes import procs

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
                sh(
                    "ip",
                    "link",
                    "add",
                    f"ivrl{tag}p{i}",
                    "type",
                    "veth",
                    "peer",
                    "name",
                    f"ivrl{tag}q{i}",
                )
                sh("ip", "link", "set", f"ivrl{tag}p{i}", "netns", ns)
                sh("ip", "link", "set", f"ivrl{tag}q{i}", "netns", self.switch)
                sh("ip", "-n", self.switch, "link", "set", f"ivrl{tag}q{i}", "master", "br0", "up")
                sh("ip", "-n", ns, "link", "set", f"ivrl{tag}p{i}", "name", "eth0")
                sh("ip", "-n", ns, "addr", "add", f"{self.ip[h]}/24", "dev", "eth0")
                sh("ip", "-n", ns, "link", "set", "eth0", "up")
                sh("ip", "-n", ns, "link", "set", "lo", "up")
                if multicast:
                    sh("ip", "-n", ns, "route", "add", "224.0.0.0/4", "dev", "eth0")
                else:  # the switch drops multicast (like many Wi-Fi and robot networks)
                    sh(
                        "ip",
                        "-n",
                        self.switch,
                        "link",
                        "set",
                        f"ivrl{tag}q{i}",
                        "type",
                        "bridge_slave",
                        "mcast_flood",
                        "off",
                    )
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
    env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"  # real network traffic, no shared memory
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery
    if peers:
        env["ROS_STATIC_PEERS"] = ";".join(peers)
    else:
        env.pop("ROS_STATIC_PEERS", None)
    return env

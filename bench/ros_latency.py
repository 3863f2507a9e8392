"""ROS benchmark: agent_node observation-to-action latency, RSS and lockstep team steps/s, for
each agent backend (torch, onnx).

    PYTHONPATH=. python bench/ros_latency.py [--n 500] [--seconds 15] [--backends torch,onnx]

Printed beside the floor measured in the same run: a raw rclpy round trip of a message of the
same size (an echo node in another process: Float32MultiArray in, Int32MultiArray out).
1. raw round trip: probe -> echo process -> probe, sequential, ``--n`` messages; then the same
   with an HMAC-SHA256 on both messages (the echo verifies the request and signs its reply;
   ``bench/step_hmac.py``), and the per-message cost of signing and verifying in-process: what
   signing every per-step topic would cost (they are not signed; docs/performance.md);
2. agent latency, per backend: probe publishes an observation to ``/ugv_0/obs`` of an agent_node
   acting from a checkpoint (torch: the .pt, onnx: its ivrl_export .onnx) and waits for its
   ``action`` (includes decoding, the network step with n = 1, selection, 3 publishes); then the
   agent process's resident memory (VmRSS);
3. lockstep team, per backend: arena_node + one agent_node per robot (5 for
   heterogeneous_melee), no trainer, steps/s counted on ``/arena/step`` over ``--seconds`` after
   a warm-up; mean agent RSS at the end;
4. the same team learning: + central_trainer (agents take its latched weights or ONNX model;
   updates every 8 episodes, during which it keeps collecting).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import procs, qos
from ivrl_ros.nodes.probe import Probe

sys.path.insert(0, str(Path(__file__).resolve().parent))
import step_hmac  # bench/ beside this file

REPO = Path(__file__).resolve().parents[1]


def echo_main(signed: bool = False) -> int:
    """The raw floor: a minimal rclpy node answering each Float32MultiArray with 4 int32
    (``signed``: it verifies the request's HMAC and signs its reply, ``bench/step_hmac.py``)."""
    import array

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from std_msgs.msg import Float32MultiArray, Int32MultiArray

    from ivrl_ros.nodes.cli import make_executor

    rclpy.init()
    node = Node("echo")
    pub = node.create_publisher(Int32MultiArray, "/bench/reply", qos.LOCKSTEP_QOS)

    def on_msg(msg):
        if signed:
            step_hmac.verify(msg)
        out = Int32MultiArray()
        out.data = array.array("i", [int(msg.data[0]), int(msg.data[1]), 1, 0])
        pub.publish(step_hmac.sign(out) if signed else out)

    node.create_subscription(Float32MultiArray, "/bench/request", on_msg, qos.LOCKSTEP_QOS)
    ex = make_executor()  # the same executor the nodes spin
    ex.add_node(node)
    try:
        while rclpy.ok():
            ex.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    return 0


def make_checkpoint(path: Path, scenario: str) -> None:
    """A fresh policy's checkpoint for the agents to act from, and its ONNX export beside it."""
    from ivrl_ros.learning.deploy.onnx_export import export_checkpoint
    from ivrl_ros.learning.training_state import TrainingState, new_actor

    TrainingState(new_actor(scenario)).save(path)
    export_checkpoint(path, path.with_suffix(".onnx"))


def rss_mb(proc) -> float:
    """Resident memory (VmRSS) of a process, in MB (the ROS bootstrapper keeps the pid)."""
    for line in Path(f"/proc/{proc.pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def cpu_seconds(procs_) -> float:
    """user + system CPU seconds used so far by these processes (all their threads)."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0
    for p in procs_:
        try:
            fields = Path(f"/proc/{p.pid}/stat").read_text().rsplit(")", 1)[1].split()
            total += int(fields[11]) + int(fields[12])  # utime, stime
        except (FileNotFoundError, IndexError):
            pass
    return total / tick


def load_avg() -> str:
    """The 1, 5 and 15 minute load averages (other work on the machine skews the figures)."""
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def percentiles(x) -> str:
    """p50 / p99 of seconds ``x``, in ms."""
    x = np.asarray(x) * 1e3
    return f"p50 {np.percentile(x, 50):6.3f} ms  p99 {np.percentile(x, 99):6.3f} ms  (n={len(x)})"


def round_trips(probe, pub_topic, reply_topic, make_msg, n, key):
    """Sequential request/reply: returns the list of round-trip seconds."""
    replies = probe.received[reply_topic]
    out = []
    for k in range(n):
        before = len(replies)
        msg = make_msg(k)
        t0 = time.perf_counter()
        probe.publish(pub_topic, msg)
        probe.wait_for(
            lambda before=before, k=k: len(replies) > before and key(replies[-1]) == k,
            10.0,
            f"reply {k} on {reply_topic}",
        )
        out.append(probe.stamps[reply_topic][-1] - t0)
    return out


@dataclass
class Bench:
    """What every measurement shares: the probe, node environment, scenario and checkpoint."""

    probe: Probe
    env_vars: dict
    tmp: Path
    scenario: str
    info: dict
    obs: np.ndarray  # (n_agents, obs_dim) a first observation
    avail: np.ndarray  # (n_agents, n_actions)
    ck: Path

    def spawn(self, running: list, log: str, cmd: list[str]) -> None:
        """Start ``cmd`` (logging to ``<tmp>/<log>.log``); ``running`` is what gets stopped."""
        running.append(procs.spawn(cmd, self.env_vars, self.tmp / f"{log}.log", cwd=str(REPO)))

    def agent_cmd(self, robot: str, backend: str, *params: str, policy: bool = True) -> list[str]:
        """agent_node for ``robot`` on ``backend`` (acting from the checkpoint or its ONNX
        export if ``policy``) with extra ``-p`` parameters."""
        if policy:
            ck = self.ck.with_suffix(".onnx") if backend == "onnx" else self.ck
            params = (f"checkpoint:={ck}", *params)
        return procs.module_cmd(
            "agent_node",
            "--ros-args",
            "-r",
            f"__ns:=/{robot}",
            *[a for q in (f"backend:={backend}", *params) for a in ("-p", q)],
        )


def measure_raw(b: Bench, running: list, n: int, signed: bool = False) -> list[float]:
    """1. raw rclpy round trip (echo process), an observation-sized message (``signed``: with
    an HMAC on request and reply, checked at each end)."""
    from std_msgs.msg import Float32MultiArray, Int32MultiArray

    flag = "--echo-hmac" if signed else "--echo"
    b.spawn(running, f"echo{flag[6:]}", [sys.executable, str(Path(__file__).resolve()), flag])
    b.probe.publisher("/bench/request", Float32MultiArray, qos.LOCKSTEP_QOS)
    b.probe.listen("/bench/reply", Int32MultiArray, qos.LOCKSTEP_QOS)
    b.probe.wait_subscribed("/bench/request", 1, 60)
    b.probe.wait_publishers("/bench/reply", 1, 60)
    mk = lambda k: tc.encode_obs(k, k, False, b.obs[0], b.avail[0])
    if signed:
        mk = lambda k, plain=mk: step_hmac.sign(plain(k))
        key = lambda m: int(step_hmac.verify(m).data[0])  # the probe checks the reply's MAC
    else:
        key = lambda m: int(m.data[0])
    round_trips(b.probe, "/bench/request", "/bench/reply", mk, 50, key)
    return round_trips(
        b.probe,
        "/bench/request",
        "/bench/reply",
        lambda k: mk(k + 1000),
        n,
        lambda m: key(m) - 1000,
    )


def measure_agent(b: Bench, running: list, n: int, backend: str) -> tuple[list[float], float]:
    """2. agent_node observation -> action, acting from the checkpoint: (seconds, RSS MB)."""
    from std_msgs.msg import Float32MultiArray, Int32MultiArray

    robot = b.info["agent_names"][0]
    b.spawn(running, f"agent_{backend}", b.agent_cmd(robot, backend, "seed:=0"))
    obs_t, act_t = tc.robot_topic(robot, tc.OBS), tc.robot_topic(robot, tc.ACTION)
    b.probe.publisher(obs_t, Float32MultiArray, qos.LOCKSTEP_QOS)
    b.probe.listen(act_t, Int32MultiArray, qos.LOCKSTEP_QOS)
    b.probe.wait_subscribed(obs_t, 1, 60)
    # request g is step g % 64 of episode g // 64 (an agent refuses steps past the episode limit)
    mk = lambda g: tc.encode_obs(g // 64, g % 64, False, b.obs[0], b.avail[0])
    index = lambda m: int(m.data[0]) * 64 + int(m.data[1])
    round_trips(b.probe, obs_t, act_t, mk, 50, index)
    times = round_trips(b.probe, obs_t, act_t, lambda k: mk(k + 50), n, lambda m: index(m) - 50)
    return times, rss_mb(running[-1])


def steps_per_second(
    b: Bench, running: list, seconds: float, what: str, part: list | None = None
) -> tuple[float, float, list, float]:
    """Count ``/arena/step`` over ``seconds`` after a 2 s warm-up: (steps/s, node CPU ms per
    step, every step message received, CPU ms per step of the processes in ``part``)."""
    from std_msgs.msg import Float32MultiArray

    steps = b.probe.listen(tc.ARENA_STEP, Float32MultiArray, qos.LOCKSTEP_QOS)
    steps.clear()
    b.probe.wait_for(lambda: len(steps) > 0, 120, what)
    b.probe.spin(2.0)  # warm-up
    part = part or []
    n0, t0, c0, p0 = len(steps), time.perf_counter(), cpu_seconds(running), cpu_seconds(part)
    b.probe.spin(seconds)
    rate = (len(steps) - n0) / (time.perf_counter() - t0)
    n = max(1, len(steps) - n0)
    cpu_ms = 1e3 * (cpu_seconds(running) - c0) / n
    return rate, cpu_ms, list(steps), 1e3 * (cpu_seconds(part) - p0) / n


def measure_lockstep(
    b: Bench, running: list, seconds: float, backend: str
) -> tuple[float, float, int, float, float]:
    """3. lockstep team steps/s, agents acting from the checkpoint, no trainer:
    (steps/s, node CPU ms per step, fallback actions seen, mean agent RSS MB, agents' CPU ms
    per step)."""
    for r in b.info["agent_names"]:
        b.spawn(running, f"{r}_{backend}", b.agent_cmd(r, backend))
    agents = list(running)
    b.spawn(
        running,
        "arena",
        procs.module_cmd(
            "arena_node",
            "--ros-args",
            "-p",
            f"scenario:={b.scenario}",
            "-p",
            "mode:=lockstep",
            "-p",
            "wait_for_agents:=120.0",
        ),
    )
    rate, cpu_ms, steps, agents_ms = steps_per_second(
        b, running, seconds, "the first lockstep step", agents
    )
    n = len(b.info["agent_names"])
    fallbacks = int(sum(np.frombuffer(m.data, np.float32)[-n:].sum() for m in steps))
    return rate, cpu_ms, fallbacks, float(np.mean([rss_mb(p) for p in agents])), agents_ms


def measure_learning(b: Bench, running: list, seconds: float, backend: str) -> tuple[float, float]:
    """4. the same team learning: + central_trainer (subscribes to every topic, updates every 8
    episodes while it keeps collecting); the agents take its latched weights."""
    b.spawn(
        running,
        "trainer",
        procs.module_cmd(
            "central_trainer",
            "--ros-args",
            "-p",
            f"scenario:={b.scenario}",
            "-p",
            f"checkpoint_path:={b.tmp / 'trainer.pt'}",
        ),
    )
    for r in b.info["agent_names"]:
        b.spawn(running, f"{r}_learn_{backend}", b.agent_cmd(r, backend, policy=False))
    b.spawn(
        running,
        "arena_learn",
        procs.module_cmd(
            "arena_node",
            "--ros-args",
            "-p",
            f"scenario:={b.scenario}",
            "-p",
            "wait_for_agents:=120.0",
            "-p",
            "wait_for_trainer:=true",
            "-p",
            "seed:=1",
        ),
    )
    rate, cpu_ms, _, _ = steps_per_second(b, running, seconds, "the first learning step")
    return rate, cpu_ms


def stopped(running: list) -> None:
    """Stop every process of a measurement (the next one starts from a quiet graph)."""
    procs.stop(running)
    running.clear()


def parse_args(argv=None) -> argparse.Namespace:
    """Command-line options (``--echo`` runs the echo process itself)."""
    import sim

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=500, help="round trips per latency measurement")
    ap.add_argument("--seconds", type=float, default=15.0, help="lockstep measurement window")
    ap.add_argument("--scenario", default=sim.DEFAULT_SCENARIO)
    ap.add_argument(
        "--backends",
        default="torch,onnx",
        help="agent backends to measure, comma-separated (torch, onnx)",
    )
    ap.add_argument(
        "--no-trainer",
        dest="with_trainer",
        action="store_false",
        help="skip the lockstep measurement with central_trainer learning",
    )
    ap.add_argument("--echo", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--echo-hmac", action="store_true", help=argparse.SUPPRESS)
    return ap.parse_args(argv)


def make_bench(scenario: str) -> Bench:
    """Isolated ROS environment, a first observation, a checkpoint, the probe."""
    import sim

    env_vars = procs.ros_env(procs.unique_domain_id())
    os.environ.update(env_vars)
    env_vars["PYTHONPATH"] = str(REPO) + os.pathsep + env_vars.get("PYTHONPATH", "")
    env = sim.make_env(scenario)
    info = env.get_env_info()
    obs, _ = env.reset(seed=0)
    tmp = Path(tempfile.mkdtemp(prefix="ros_bench_"))
    make_checkpoint(tmp / "checkpoint.pt", scenario)
    return Bench(
        Probe("bench"),
        env_vars,
        tmp,
        scenario,
        info,
        obs,
        env.get_avail_actions(),
        tmp / "checkpoint.pt",
    )


def main(argv=None) -> int:
    """Run the measurements in order, each on a quiet graph, then print them together."""
    a = parse_args(argv)
    if a.echo or a.echo_hmac:
        return echo_main(signed=a.echo_hmac)
    backends = [x for x in a.backends.split(",") if x]
    unknown = sorted(set(backends) - {"torch", "onnx"})
    if unknown:
        raise SystemExit(f"ros_latency: unknown backend(s) {unknown} (torch, onnx)")
    b = make_bench(a.scenario)
    running: list = []
    agent, team, learn = {}, {}, {}
    try:
        raw = measure_raw(b, running, a.n)
        stopped(running)
        raw_signed = measure_raw(b, running, a.n, signed=True)
        stopped(running)
        codec = step_hmac.codec_costs(b.obs[0], b.avail[0])
        for backend in backends:
            agent[backend] = measure_agent(b, running, a.n, backend)
            stopped(running)
        for backend in backends:
            team[backend] = measure_lockstep(b, running, a.seconds, backend)
            stopped(running)
        if a.with_trainer:
            for backend in backends:
                learn[backend] = measure_learning(b, running, a.seconds, backend)
                stopped(running)
    finally:
        procs.stop(running)
        b.probe.close()

    n_agents, A = len(b.info["agent_names"]), int(b.info["n_actions"])
    raw_p50, raw_p99 = np.percentile(raw, 50), np.percentile(raw, 99)
    print(
        f"ROS latency benchmark ({a.scenario}, {os.cpu_count()} CPUs, load average "
        f"{load_avg()}, {len(b.obs[0]) + A + 3} float32 observation message)"
    )
    print(f"  raw rclpy round trip (echo process)   {percentiles(raw)}")
    extra = np.percentile(raw_signed, 50) - raw_p50
    print(
        f"  ... with HMAC-SHA256 on both messages {percentiles(raw_signed)}  "
        f"(+{extra * 1e6:.0f} us p50 per round trip: 2 signatures, 2 checks)"
    )
    for rec, (enc, enc_s, dec, dec_v) in codec.items():
        print(
            f"  {rec:<6} record, in-process: encode {enc:5.1f} us, + sign {enc_s - enc:5.1f} us; "
            f"decode {dec:5.1f} us, + verify {dec_v - dec:5.1f} us"
        )
    signs, checks = step_hmac.messages_per_step(n_agents)
    per_msg = [(c[1] - c[0], c[3] - c[2]) for c in codec.values()]
    sign_us, check_us = (float(np.mean([p[k] for p in per_msg])) for k in (0, 1))
    print(
        f"  per lockstep step, every per-step record signed: {signs} signatures + {checks} "
        f"checks = ~{(signs * sign_us + checks * check_us) / 1e3:.2f} ms CPU (mean of the two "
        "records above)"
    )
    for backend, (times, rss) in agent.items():
        print(
            f"  agent_node obs -> action, {backend:<5}      {percentiles(times)}  "
            f"= {np.percentile(times, 50) / raw_p50:.2f}x / {np.percentile(times, 99) / raw_p99:.2f}x raw;"
            f"  RSS {rss:.0f} MB"
        )
    for backend, (rate, cpu_ms, fallbacks, rss, agents_ms) in team.items():
        print(
            f"  lockstep team, {n_agents} {backend} agents      {rate:8.1f} steps/s "
            f"(fallback actions: {fallbacks}; floor 1/raw p50 = {1 / raw_p50:.0f}/s; "
            f"agent RSS {rss:.0f} MB)"
        )
        print(
            f"      node CPU per lockstep step          {cpu_ms:8.2f} ms (arena + agents, all threads;"
            f" {os.cpu_count()} idle cores would allow ~{os.cpu_count() * 1e3 / cpu_ms:.0f} steps/s;"
            f" agents {agents_ms:.2f} ms = {agents_ms / n_agents:.2f} ms each)"
        )
    for backend, (rate, cpu_ms) in learn.items():
        print(
            f"  ... + central_trainer (learning), {backend:<5} {rate:8.1f} steps/s "
            f"({cpu_ms:.2f} ms node CPU per step)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

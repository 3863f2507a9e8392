"""ROS benchmark: agent_node observation-to-action latency and lockstep team steps/s.

    PYTHONPATH=. python bench/ros_latency.py [--n 500] [--seconds 15]

Printed beside the floor measured in the same run: a raw rclpy round trip of a message of the
same size (an echo node in another process: Float32MultiArray in, Int32MultiArray out).
1. raw round trip: probe -> echo process -> probe, sequential, ``--n`` messages;
2. agent latency: probe publishes an observation to ``/ugv_0/obs`` of an agent_node acting from a
   checkpoint and waits for its ``action`` (includes decoding, Actor.act with n = 1, 3 publishes);
3. lockstep team: arena_node + one agent_node per robot (5 for heterogeneous_melee), no trainer,
   steps/s counted on ``/arena/step`` over ``--seconds`` after a warm-up;
4. the same team learning: + central_trainer (agents take its latched weights; updates every 8
   episodes, during which it keeps collecting).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def echo_main() -> int:
    """The raw floor: a minimal rclpy node answering each Float32MultiArray with 4 int32."""
    import array
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from ivrl_ros.nodes.cli import make_executor
    from rclpy.node import Node
    from std_msgs.msg import Float32MultiArray, Int32MultiArray
    from ivrl_ros.nodes import contract as tc
    rclpy.init()
    node = Node("echo")
    pub = node.create_publisher(Int32MultiArray, "/bench/reply", tc.LOCKSTEP_QOS)

    def on_msg(msg):
        out = Int32MultiArray()
        out.data = array.array("i", [int(msg.data[0]), int(msg.data[1]), 1, 0])
        pub.publish(out)
    node.create_subscription(Float32MultiArray, "/bench/request", on_msg, tc.LOCKSTEP_QOS)
    ex = make_executor()  # the same executor the nodes spin
    ex.add_node(node)
    try:
        while rclpy.ok():
            ex.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    return 0


def make_checkpoint(path: Path, scenario: str) -> None:
    from ivrl_ros.learning import checkpoint as ckpt
    from ivrl_ros.nodes.central_trainer import checkpoint_data, fresh_actor
    ckpt.save_checkpoint(path, checkpoint_data(fresh_actor(scenario)))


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
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def percentiles(x) -> str:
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
        probe.wait_for(lambda: len(replies) > before and key(replies[-1]) == k, 10.0,
                       f"reply {k} on {reply_topic}")
        out.append(probe.stamps[reply_topic][-1] - t0)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=500, help="round trips per latency measurement")
    ap.add_argument("--seconds", type=float, default=15.0, help="lockstep measurement window")
    ap.add_argument("--scenario", default="heterogeneous_melee")
    ap.add_argument("--no-trainer", dest="with_trainer", action="store_false",
                    help="skip the lockstep measurement with central_trainer learning")
    ap.add_argument("--echo", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.echo:
        return echo_main()

    from std_msgs.msg import Float32MultiArray, Int32MultiArray
    import sim
    from ivrl_ros.nodes import contract as tc, procs
    from ivrl_ros.nodes.probe import Probe

    env_vars = procs.ros_env(procs.unique_domain_id())
    os.environ.update(env_vars)
    env_vars["PYTHONPATH"] = str(REPO) + os.pathsep + env_vars.get("PYTHONPATH", "")
    env = sim.make_env(a.scenario)
    info = env.get_env_info()
    obs, _ = env.reset(seed=0)
    avail = env.get_avail_actions()
    d, A = int(info["obs_shape"]), int(info["n_actions"])
    tmp = Path(tempfile.mkdtemp(prefix="ros_bench_"))
    ck = tmp / "checkpoint.pt"
    make_checkpoint(ck, a.scenario)
    probe = Probe("bench")
    running = []
    try:
        # 1. raw rclpy round trip, same message size as an observation
        running.append(procs.spawn([sys.executable, str(Path(__file__).resolve()), "--echo"],
                                   env_vars, tmp / "echo.log"))
        probe.publisher("/bench/request", Float32MultiArray, tc.LOCKSTEP_QOS)
        probe.listen("/bench/reply", Int32MultiArray, tc.LOCKSTEP_QOS)
        probe.wait_subscribed("/bench/request", 1, 60)
        probe.wait_publishers("/bench/reply", 1, 60)
        mk = lambda k: tc.encode_obs(k, k, False, obs[0], avail[0])  # noqa: E731
        round_trips(probe, "/bench/request", "/bench/reply", mk, 50, lambda m: int(m.data[0]))
        raw = round_trips(probe, "/bench/request", "/bench/reply", lambda k: mk(k + 1000), a.n,
                          lambda m: int(m.data[0]) - 1000)
        procs.stop(running)
        running.clear()

        # 2. agent_node observation -> action
        robot = info["agent_names"][0]
        running.append(procs.spawn(procs.module_cmd(
            "agent_node", "--ros-args", "-r", f"__ns:=/{robot}", "-p", f"checkpoint:={ck}",
            "-p", "seed:=0"), env_vars, tmp / "agent.log", cwd=str(REPO)))
        obs_t, act_t = tc.robot_topic(robot, tc.OBS), tc.robot_topic(robot, tc.ACTION)
        probe.publisher(obs_t, Float32MultiArray, tc.LOCKSTEP_QOS)
        probe.listen(act_t, Int32MultiArray, tc.LOCKSTEP_QOS)
        probe.wait_subscribed(obs_t, 1, 60)
        mk2 = lambda k: tc.encode_obs(0, k, False, obs[0], avail[0])  # noqa: E731
        round_trips(probe, obs_t, act_t, mk2, 50, lambda m: int(m.data[1]))
        agent = round_trips(probe, obs_t, act_t, lambda k: mk2(k + 50), a.n,
                            lambda m: int(m.data[1]) - 50)
        procs.stop(running)
        running.clear()

        # 3. lockstep team steps/s
        for r in info["agent_names"]:
            running.append(procs.spawn(procs.module_cmd(
                "agent_node", "--ros-args", "-r", f"__ns:=/{r}", "-p", f"checkpoint:={ck}"),
                env_vars, tmp / f"{r}.log", cwd=str(REPO)))
        running.append(procs.spawn(procs.module_cmd(
            "arena_node", "--ros-args", "-p", f"scenario:={a.scenario}", "-p", "mode:=lockstep",
            "-p", "wait_for_agents:=120.0"), env_vars, tmp / "arena.log", cwd=str(REPO)))
        steps = probe.listen(tc.ARENA_STEP, Float32MultiArray, tc.LOCKSTEP_QOS)
        probe.wait_for(lambda: len(steps) > 0, 120, "the first lockstep step")
        probe.spin(2.0)  # warm-up
        n0, t0, c0 = len(steps), time.perf_counter(), cpu_seconds(running)
        probe.spin(a.seconds)
        rate = (len(steps) - n0) / (time.perf_counter() - t0)
        cpu_ms = 1e3 * (cpu_seconds(running) - c0) / max(1, len(steps) - n0)
        fallbacks = int(sum(np.frombuffer(m.data, np.float32)[-len(info['agent_names']):].sum()
                            for m in steps))
        procs.stop(running)
        running.clear()

        # 4. the same team learning: + central_trainer (subscribes to every topic, updates)
        learn_rate = None
        if a.with_trainer:
            running.append(procs.spawn(procs.module_cmd(
                "central_trainer", "--ros-args", "-p", f"scenario:={a.scenario}",
                "-p", f"checkpoint_path:={tmp / 'trainer.pt'}"), env_vars, tmp / "trainer.log",
                cwd=str(REPO)))
            for r in info["agent_names"]:
                running.append(procs.spawn(procs.module_cmd(
                    "agent_node", "--ros-args", "-r", f"__ns:=/{r}"), env_vars,
                    tmp / f"{r}_learn.log", cwd=str(REPO)))
            running.append(procs.spawn(procs.module_cmd(
                "arena_node", "--ros-args", "-p", f"scenario:={a.scenario}",
                "-p", "wait_for_agents:=120.0", "-p", "wait_for_trainer:=true",
                "-p", "seed:=1"), env_vars, tmp / "arena_learn.log", cwd=str(REPO)))
            steps.clear()
            probe.wait_for(lambda: len(steps) > 0, 120, "the first learning step")
            probe.spin(2.0)
            n0, t0, c0 = len(steps), time.perf_counter(), cpu_seconds(running)
            probe.spin(a.seconds)
            learn_rate = (len(steps) - n0) / (time.perf_counter() - t0)
            learn_cpu_ms = 1e3 * (cpu_seconds(running) - c0) / max(1, len(steps) - n0)
    finally:
        procs.stop(running)
        probe.close()

    print(f"ROS latency benchmark ({a.scenario}, {os.cpu_count()} CPUs, load average "
          f"{load_avg()}, {len(obs[0]) + A + 3} float32 observation message)")
    print(f"  raw rclpy round trip (echo process)   {percentiles(raw)}")
    print(f"  agent_node obs -> action              {percentiles(agent)}")
    print(f"  lockstep team, {len(info['agent_names'])} agent processes     {rate:8.1f} steps/s "
          f"(fallback actions: {fallbacks}; floor 1/raw p50 = {1 / np.percentile(raw, 50):.0f}/s)")
    print(f"      node CPU per lockstep step          {cpu_ms:8.2f} ms (arena + agents, all threads;"
          f" {os.cpu_count()} idle cores would allow ~{os.cpu_count() * 1e3 / cpu_ms:.0f} steps/s)")
    if learn_rate is not None:
        print(f"  ... + central_trainer (learning)       {learn_rate:8.1f} steps/s "
              f"({learn_cpu_ms:.2f} ms node CPU per step)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

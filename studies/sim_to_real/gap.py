"""The sim-to-real gap: the same trained checkpoints played greedy in the arena (lockstep and
free-running) and on the stand-in bases through ``obs_bridge`` (noise and latency off, then on),
over the same episodes (run seed ``--seed``: episode e is ``sim.episode_seed(seed, e)`` in the
arena and in the referee alike). One row per (run, setting) in ``gap.csv`` beside this file;
rows already there are skipped, so an interrupted campaign resumes.

    . install/setup.bash
    PYTHONPATH=. python studies/sim_to_real/gap.py runs/sweeps/procedural/ivdac_mix_procedural_mission_s0 \
        [more runs] [--episodes 100] [--settings arena_lockstep,arena_free,bridge_agile,bridge_clean,bridge_noisy]

Every setting runs ONNX agents (``ivrl_export`` of the run's final checkpoint), as on a robot.
Free-running settings run robot time ``--time-scale`` times the wall clock: the bridge and the
bases take ``time_scale``, the free arena steps at ``time_scale / step_seconds`` Hz, so both give
the agents the same wall time per step.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

import numpy as np
from rows import DEFAULT_SETTINGS, FACTOR_SETTINGS, append, done

import sim
from ivrl_ros.learning.deploy.onnx_export import export_checkpoint
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import procs, qos
from ivrl_ros.nodes.probe import Probe

HERE = Path(__file__).resolve().parent
OUT = HERE / "gap.csv"
FIELDS = [
    "run", "algorithm", "scenario", "train_seed", "setting", "episodes", "win_rate",
    "rescued_mean", "steps_mean", "eval_seed", "time_scale", "wall_s",
]  # fmt: skip
#: what the stand-in bases vary per setting (standin_base parameters; robot time)
NOISY = {"latency": 0.1, "pos_noise": 0.05, "heading_noise": 0.05}
#: a diagnostic: bases close to the arena's motion (near-instant turns and speed changes)
AGILE = {"max_accel": 100.0, "max_turn_rate": 30.0, "uav_tau": 0.02}
BRIDGED = ("cooperative_mission", "procedural_mission")  # what obs_bridge observes
SETTINGS = {
    "arena_lockstep": ("arena", {"mode": "lockstep"}),
    "arena_free": ("arena", {"mode": "free"}),
    "bridge_agile": ("bridge", AGILE),
    "bridge_clean": ("bridge", {}),
    "bridge_noisy": ("bridge", NOISY),
    # one factor of AGILE at a time (a diagnostic of which limit costs the bridge its wins)
    "bridge_fast_turns": ("bridge", {"max_turn_rate": AGILE["max_turn_rate"]}),
    "bridge_fast_accel": ("bridge", {"max_accel": AGILE["max_accel"]}),
    "bridge_no_uav_lag": ("bridge", {"uav_tau": AGILE["uav_tau"]}),
}
assert set(DEFAULT_SETTINGS + FACTOR_SETTINGS) == set(SETTINGS)  # the table lays them out
# (its SYNCED_SETTINGS columns were measured at tag step-on-world (commit 3c8f346), with obs_bridge's step_on)


def arena_episodes(scenario: str, policy: Path, mode: str, a, work: Path) -> list[dict]:
    """``team --no-trainer`` with the ONNX policy: arena_node + one agent_node per robot."""
    from ivrl_ros.nodes.team import Team, build_parser

    step = float(sim.make_env(scenario).dt)
    argv = ["--no-trainer", "--checkpoint", str(policy), "--backend", "onnx", "--greedy"]
    argv += ["--scenario", scenario, "--seed", str(a.seed), "--mode", mode]
    argv += ["--control-rate", str(a.time_scale / step), "--episodes", str(a.episodes)]
    argv += ["--duration", "0", "--no-gif", "--no-plot", "--run-dir", str(work / mode)]
    domain = procs.claim_domain_id()
    try:
        team = Team(build_parser().parse_args([*argv, "--domain-id", str(domain)]))
        if team.main() != 0:
            raise RuntimeError(f"team exited non-zero; logs in {work / mode}")
        return team.episodes[: a.episodes]
    finally:
        procs.release_domain_id(domain)


def bridge_episodes(scenario: str, policy: Path, base: dict, a, work: Path) -> list[dict]:
    """Stand-in bases + referee + obs_bridge + one agent_node per robot, no arena. Prints how
    old the bridge's inputs were (its /diagnostics) at the end."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist
    from std_msgs.msg import Float32MultiArray, String
    from visualization_msgs.msg import MarkerArray

    from ivrl_ros.nodes import bridge_contract as bc
    from ivrl_ros.nodes.diagnostics import DIAGNOSTICS, values_of

    env0 = sim.make_env(scenario)
    info = env0.get_env_info()
    names, speeds = info["agent_names"], env0.units.speed[: env0.n_agents]
    procedural = bool(getattr(env0.config, "procedural", None))
    domain = procs.claim_domain_id()
    env = procs.ros_env(domain)
    nodes = procs.NodeGroup(env, work / "logs")
    probe = Probe("gap_monitor", domain_id=domain)
    events = probe.listen(tc.ARENA_EPISODE, String, qos.EVENTS_QOS)
    diags = probe.listen(DIAGNOSTICS, DiagnosticArray, 10)
    timed = (
        (bc.WORLD_ENTITIES, MarkerArray, qos.VIZ_QOS),
        (tc.robot_topic(names[0], tc.OBS), Float32MultiArray, qos.step_qos("free")),
        (tc.robot_topic(names[0], tc.CMD_VEL), Twist, qos.VIZ_QOS),
    )
    for topic, mtype, profile in timed:
        probe.listen(topic, mtype, profile)
    ros, scale = "--ros-args", ["-p", f"time_scale:={a.time_scale}", "-p", f"scenario:={scenario}"]
    try:
        for r, v in zip(names, speeds):
            p = ["backend:=onnx", f"checkpoint:={policy}", "mode:=free", "greedy:=true"]
            p += [f"max_speed:={float(v)}", "seed:=5"]
            nodes.start(f"agent_{r}", "agent_node", ros, "-r", f"__ns:=/{r}", *_p(p))
        noise = [f"{k}:={v}" for k, v in base.items()]
        nodes.start("standin_base", "standin_base", ros, *scale, *_p(noise))
        bridge = [f"obstacles:={'world' if procedural else 'scenario'}"]
        nodes.start("obs_bridge", "obs_bridge", ros, *scale, *_p(bridge))
        ref = [f"episodes:={a.episodes}", f"seed:={a.seed}", f"episode_readers:={len(names) + 2}"]
        ref.append(f"publish_obstacles:={'true' if procedural else 'false'}")
        nodes.start("standin_referee", "standin_referee", ros, *scale, *_p(ref))
        ends = lambda: [
            e
            for e in (tc.decode_json(m, "episode event") for m in events)
            if e.get("event") == "end"
        ]
        probe.wait_for(lambda: len(ends()) >= a.episodes, 60 + 60 * a.episodes, "the episodes")
        ages = next((v for m in reversed(diags) if (v := values_of(m, "/obs_bridge"))), {})
        ages = {k: v for k, v in ages.items() if "_age_" in k}
        print(f"[gap] obs_bridge input ages (wall s, last 100 steps): {ages}", flush=True)
        agent = f"/{names[0]}/agent"
        acted = next((v for m in reversed(diags) if (v := values_of(m, agent))), {})
        keys = ("observations", "actions", "obs_rejected", "obs_stale", "watchdog_trips")
        print(f"[gap] {agent}: { ({k: acted.get(k) for k in keys}) }", flush=True)
        print(
            f"[gap] step timing of {names[0]} (wall s, median [90th pct]): "
            f"{step_timing(*(probe.stamps[t] for t, _, _ in timed))}",
            flush=True,
        )
        return ends()[: a.episodes]
    finally:
        nodes.stop_all()
        probe.close()
        procs.release_domain_id(domain)


def step_timing(world: list[float], obs: list[float], cmd: list[float]) -> dict:
    """From the arrival times (one process's clock) of the referee's world snapshots, one
    robot's observations and its cmd_vel: per observation, how long after the latest snapshot
    it came (the bridge's phase), how long its command took (the agent), and how much of the
    referee's step was left when the command came (the time it drives before being scored)."""
    world, cmd = np.array(world), np.array(cmd)
    rows = []
    for t in obs:
        w, c = world[world <= t], cmd[cmd >= t]
        later = world[world > t]
        if len(w) and len(c) and len(later):
            rows.append((t - w[-1], c[0] - t, later[0] - c[0]))
    if not rows:
        return {}
    a = np.array(rows)
    q = lambda k: f"{np.median(a[:, k]):.4f} [{np.percentile(a[:, k], 90):.4f}]"
    return {"bridge_after_world": q(0), "agent": q(1), "left_of_step": q(2), "n": len(a)}


def _p(values: list[str]) -> list[str]:
    return [x for v in values for x in ("-p", v)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders (their checkpoint.pt)")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument(
        "--settings", default=",".join(DEFAULT_SETTINGS), help=f"of {', '.join(SETTINGS)}"
    )
    ap.add_argument("--seed", type=int, default=777, help="run seed of the played episodes")
    ap.add_argument("--time-scale", type=float, default=4.0)
    ap.add_argument("--work", type=Path, default=Path("runs/sim_to_real"))
    ap.add_argument("--out", type=Path, default=OUT, help="the rows' CSV")
    a = ap.parse_args()
    # a kill stops the nodes too (the finally blocks run), not only this process
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    unknown = [x for x in a.settings.split(",") if x not in SETTINGS]
    if unknown:
        raise SystemExit(f"gap: unknown settings {unknown}; known: {', '.join(SETTINGS)}")
    have = done(a.out, "run", "setting")
    for run in a.runs:
        summary = json.loads((run / "summary.json").read_text())
        scenario, algo = summary["scenario"], summary["algo"]
        if scenario not in BRIDGED:
            raise SystemExit(f"gap: {run}: scenario {scenario!r} is not bridged ({BRIDGED})")
        policy = a.work / run.name / "policy.onnx"
        if not policy.exists():
            policy.parent.mkdir(parents=True, exist_ok=True)
            export_checkpoint(run, policy)
        for setting in a.settings.split(","):
            if (run.name, setting) in have:
                continue
            kind, opts = SETTINGS[setting]
            work = a.work / run.name / setting
            t0 = time.monotonic()
            if kind == "arena":
                eps = arena_episodes(scenario, policy, opts["mode"], a, work)
            else:
                eps = bridge_episodes(scenario, policy, opts, a, work)
            n = len(eps)
            if n < a.episodes:  # stopped early (a signal): a partial row would read as a result
                raise SystemExit(f"gap: {run.name} {setting}: {n} of {a.episodes} episodes; no row")
            row = {
                "run": run.name,
                "algorithm": algo,
                "scenario": scenario,
                "train_seed": summary["seed"],
                "setting": setting,
                "episodes": n,
                "win_rate": round(sum(bool(e["battle_won"]) for e in eps) / n, 4),
                "rescued_mean": round(sum(int(e["enemies_killed"]) for e in eps) / n, 3),
                "steps_mean": round(sum(int(e["steps"]) for e in eps) / n, 2),
                "eval_seed": a.seed,
                "time_scale": a.time_scale,
                "wall_s": round(time.monotonic() - t0, 1),
            }
            append(a.out, FIELDS, row)
            print(f"[gap] {run.name} {setting}: win {row['win_rate']:.3f} over {n} episodes "
                  f"({row['wall_s']:.0f} s)", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()

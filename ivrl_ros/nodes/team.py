"""team: bring up a whole team on loopback (arena_node + one agent_node per robot + central_trainer).

    python -m ivrl_ros.nodes.team --scenario heterogeneous_melee --duration 120

Starts every node as its own process group (ROS 2 ``launch`` is not available here), supervises
them (a crashed agent is restarted and rejoins with the latched weights; a crashed trainer is
restarted with ``resume``; a crashed arena continues numbering episodes), prints progress
(episodes, win rate, policy version, mean needs weights, steps/s), stops after ``--duration``
seconds or ``--episodes`` episodes or on Ctrl-C (SIGINT forwarded to every process group), then
writes a learning curve PNG and a GIF of one greedy episode with the final policy.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import signal
import sys
import time
from collections import deque
from pathlib import Path

from ivrl_ros.nodes import procs
from sim.paths import CONFIG_DIR

# config/nodes of the source tree, else of the install (one resolver: sim.paths)
CONFIG_NODES = CONFIG_DIR / "nodes"


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="team", description=__doc__.splitlines()[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--scenario", default="heterogeneous_melee", help="sim scenario")
    ap.add_argument("--algorithm", default="ivdac_mix", help="trainer algorithm (config/algorithms)")
    ap.add_argument("--mode", default="lockstep", choices=("lockstep", "free"),
                    help="arena stepping mode")
    ap.add_argument("--duration", type=float, default=60.0, help="stop after this many seconds")
    ap.add_argument("--episodes", type=int, default=0, help="stop after this many episodes (0: no limit)")
    ap.add_argument("--seed", type=int, default=0, help="arena and trainer seed")
    ap.add_argument("--batch-episodes", type=int, default=8, help="episodes per trainer update")
    ap.add_argument("--step-timeout", type=float, default=0.5, help="lockstep action timeout (s)")
    ap.add_argument("--control-rate", type=float, default=10.0, help="free-running steps per second")
    ap.add_argument("--run-dir", default="runs/team", help="logs, checkpoint, plot and GIF go here")
    ap.add_argument("--domain-id", type=int, default=None,
                    help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else derived from the pid)")
    ap.add_argument("--resume", action="store_true", help="trainer resumes from the run's checkpoint")
    ap.add_argument("--init-checkpoint", default="", help="warm-start the trainer from this checkpoint")
    ap.add_argument("--checkpoint", default="",
                    help="agents act from this checkpoint; with --no-trainer no learning happens")
    ap.add_argument("--no-trainer", action="store_true", help="do not start central_trainer")
    ap.add_argument("--greedy", action="store_true", help="agents act greedily")
    ap.add_argument("--config-dir", default=str(CONFIG_NODES),
                    help="folder of the nodes' --params-file YAMLs (agent, arena, central_trainer)")
    ap.add_argument("--max-restarts", type=int, default=5,
                    help="give up (stop the team, exit 1) when one node needs more restarts")
    ap.add_argument("--progress-every", type=float, default=5.0, help="seconds between progress lines")
    ap.add_argument("--no-gif", action="store_true", help="skip the rendered episode GIF")
    ap.add_argument("--no-plot", action="store_true", help="skip the learning curve PNG")
    return ap


class Team:
    def __init__(self, a: argparse.Namespace):
        import sim
        self.a = a
        self.run = Path(a.run_dir)
        (self.run / "logs").mkdir(parents=True, exist_ok=True)
        env = sim.make_env(a.scenario, seed=0)
        self.env_info = env.get_env_info()
        env.close()
        self.names = list(self.env_info["agent_names"])
        if a.domain_id is None:
            a.domain_id = int(os.environ.get("ROS_DOMAIN_ID") or procs.unique_domain_id())
        self.env = procs.ros_env(a.domain_id)
        os.environ.update({k: self.env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
        os.environ.pop("ROS_LOCALHOST_ONLY", None)
        self.ckpt = self.run / "checkpoint.pt"
        self.procs: dict[str, object] = {}
        self.restarts: dict[str, int] = {}
        self.last_episode = -1
        self.episodes: list[dict] = []
        self.metrics: list[dict] = []
        self.stop_requested = False
        self.failed = False

    # -- processes ---------------------------------------------------------------------------
    def _params_file(self, name: str) -> list[str]:
        f = Path(self.a.config_dir) / f"{name}.yaml"
        return ["--params-file", str(f)] if f.exists() else []

    def cmd(self, name: str, resume: bool = False) -> list[str]:
        a = self.a
        if name == "arena":
            return procs.module_cmd(
                "arena_node", "--ros-args", *self._params_file("arena"),
                "-p", f"scenario:={a.scenario}", "-p", f"seed:={a.seed}", "-p", f"mode:={a.mode}",
                "-p", f"step_timeout:={a.step_timeout}", "-p", f"control_rate:={a.control_rate}",
                "-p", f"first_episode:={self.last_episode + 1}",
                "-p", f"wait_for_trainer:={'false' if a.no_trainer else 'true'}")
        if name == "trainer":
            return procs.module_cmd(
                "central_trainer", "--ros-args", *self._params_file("central_trainer"),
                "-p", f"scenario:={a.scenario}", "-p", f"algorithm:={a.algorithm}",
                "-p", f"mode:={a.mode}", "-p", f"seed:={a.seed}",
                "-p", f"batch_episodes:={a.batch_episodes}",
                "-p", f"checkpoint_path:={self.ckpt}",
                "-p", f"resume:={'true' if resume else 'false'}",
                *(["-p", f"init_checkpoint:={a.init_checkpoint}"] if a.init_checkpoint else []))
        robot = name
        return procs.module_cmd(
            "agent_node", "--ros-args", "-r", f"__ns:=/{robot}", *self._params_file("agent"),
            "-p", f"mode:={a.mode}", "-p", f"greedy:={'true' if a.greedy else 'false'}",
            *(["-p", f"checkpoint:={a.checkpoint}"] if a.checkpoint else []))

    def start(self, name: str, resume: bool = False) -> None:
        self.procs[name] = procs.spawn(self.cmd(name, resume), self.env,
                                       self.run / "logs" / f"{name}.log")
        tmp = self.run / ".pids.json.tmp"
        tmp.write_text(json.dumps({k: p.pid for k, p in self.procs.items()}))
        os.replace(tmp, self.run / "pids.json")  # process ids (= group ids) of the nodes

    def start_all(self) -> None:
        if not self.a.no_trainer:
            self.start("trainer", resume=self.a.resume)
        for r in self.names:
            self.start(r)
        self.start("arena")

    def supervise(self) -> None:
        for name, p in list(self.procs.items()):
            rc = p.poll()
            if rc is None or self.stop_requested:
                continue
            if name == "arena" and self.a.episodes and len(self.episodes) >= self.a.episodes:
                continue
            self.restarts[name] = self.restarts.get(name, 0) + 1
            if self.restarts[name] > self.a.max_restarts:
                print(f"[team] {name} exited with code {rc} again; {self.a.max_restarts} restarts "
                      f"used up, stopping the team (log {self.run / 'logs' / (name + '.log')})",
                      flush=True)
                self.failed = True
                self.stop_requested = True
                return
            print(f"[team] {name} exited with code {rc}; restarting "
                  f"(restart {self.restarts[name]}, log {self.run / 'logs' / (name + '.log')})",
                  flush=True)
            self.start(name, resume=(name == "trainer"))

    # -- progress ----------------------------------------------------------------------------
    def on_episode(self, msg) -> None:
        from ivrl_ros.nodes import contract as tc
        ev = tc.decode_json(msg, "episode event")
        if ev.get("event") == "end":
            ev["t"] = time.monotonic() - self.t0
            self.episodes.append(ev)
            self.last_episode = max(self.last_episode, int(ev["episode"]))
        elif ev.get("event") == "start":
            self.last_episode = max(self.last_episode, int(ev["episode"]) - 1)

    def on_metrics(self, msg) -> None:
        from ivrl_ros.nodes import contract as tc
        m = tc.decode_json(msg, "metrics")
        m["t"] = time.monotonic() - self.t0
        m["episodes_seen"] = len(self.episodes)
        self.metrics.append(m)

    def progress(self) -> str:
        eps = self.episodes
        last = eps[-20:]
        win = sum(e["battle_won"] for e in last) / len(last) if last else float("nan")
        t = time.monotonic() - self.t0
        recent = [e for e in eps if e["t"] >= t - 10.0]
        steps = sum(e["steps"] for e in recent)
        span = min(10.0, t)
        m = self.metrics[-1] if self.metrics else {}
        w = m.get("needs_w", {})
        wtxt = " ".join(f"{k}={v:.2f}" for k, v in w.items()) or "-"
        return (f"[team] t={t:5.0f}s episodes={len(eps)} win_rate(last {len(last)})={win:.2f} "
                f"policy_version={m.get('policy_version', 0)} steps/s={steps / max(span, 1e-9):.0f} "
                f"needs_w[{wtxt}] dropped={m.get('dropped', {})} "
                f"restarts={sum(self.restarts.values())}")

    def done(self) -> bool:
        a = self.a
        if self.stop_requested:
            return True
        if a.episodes and len(self.episodes) >= a.episodes:
            return True
        return a.duration > 0 and time.monotonic() - self.t0 >= a.duration

    # -- main --------------------------------------------------------------------------------
    def main(self) -> int:
        from std_msgs.msg import String
        from ivrl_ros.nodes import contract as tc
        from ivrl_ros.nodes.probe import Probe

        def on_sigint(signum, frame):
            if self.stop_requested:  # second Ctrl-C: no more waiting
                for p in self.procs.values():
                    procs.signal_group(p, signal.SIGKILL)
                raise SystemExit(130)
            self.stop_requested = True
        signal.signal(signal.SIGINT, on_sigint)
        signal.signal(signal.SIGTERM, on_sigint)

        print(f"[team] {self.a.scenario}: {len(self.names)} robots ({', '.join(self.names)}), "
              f"mode {self.a.mode}, ROS_DOMAIN_ID={self.a.domain_id}, run dir {self.run}",
              flush=True)
        probe = Probe("team")
        probe.listen(tc.ARENA_EPISODE, String, tc.EVENTS_QOS, self.on_episode)
        probe.listen(tc.TRAINER_METRICS, String, tc.EVENTS_QOS, self.on_metrics)
        self.t0 = time.monotonic()
        self.start_all()
        next_print = self.t0 + self.a.progress_every
        try:
            while not self.done():
                probe.executor.spin_once(timeout_sec=0.1)
                self.supervise()
                if time.monotonic() >= next_print:
                    print(self.progress(), flush=True)
                    next_print += self.a.progress_every
        finally:
            print(self.progress(), flush=True)
            print("[team] stopping (SIGINT to every process group)", flush=True)
            codes = procs.stop(list(self.procs.values()), timeout=10.0)
            probe.close()
            for (name, _), rc in zip(self.procs.items(), codes):
                if rc not in (0, -signal.SIGINT, 130):
                    print(f"[team] {name} exited with code {rc}", flush=True)
        self.write_outputs()
        return 1 if self.failed else 0

    def write_outputs(self) -> None:
        with open(self.run / "episodes.csv", "w", newline="") as f:
            keys = ["episode", "steps", "return", "battle_won", "enemies_killed", "n_enemies",
                    "allies_dead", "fallbacks", "t"]
            w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
            w.writeheader()
            w.writerows(self.episodes)
        with open(self.run / "metrics.jsonl", "w") as f:
            for m in self.metrics:
                f.write(json.dumps(m) + "\n")
        if not self.a.no_plot:
            try:
                path = plot_curve(self.episodes, self.metrics, self.run / "learning_curve.png",
                                  self.a.scenario)
                print(f"[team] learning curve: {path}", flush=True)
            except Exception as e:  # plotting is a report, never a reason to fail the run
                print(f"[team] no learning curve: {type(e).__name__}: {e}", flush=True)
        if not self.a.no_gif:
            src = self.a.checkpoint if self.a.no_trainer else str(self.ckpt)
            try:
                path = render_gif(src, self.a.scenario, self.a.seed, self.run / "episode.gif")
                print(f"[team] episode GIF: {path}", flush=True)
            except Exception as e:
                print(f"[team] no episode GIF: {type(e).__name__}: {e}", flush=True)


def plot_curve(episodes: list[dict], metrics: list[dict], path: Path, title: str) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    if episodes:
        won = np.array([float(e["battle_won"]) for e in episodes])
        k = max(1, min(20, len(won)))
        roll = np.convolve(won, np.ones(k) / k, mode="valid")
        ax1.plot(np.arange(k, len(won) + 1), roll, label=f"win rate (rolling {k})")
        ret = np.array([e["return"] for e in episodes])
        ax1b = ax1.twinx()
        ax1b.plot(np.arange(1, len(ret) + 1), ret, color="tab:gray", alpha=0.4, lw=0.8)
        ax1b.set_ylabel("extrinsic return")
    ax1.set_ylabel("win rate")
    ax1.set_ylim(-0.05, 1.05)
    ax1.legend(loc="upper left")
    ax1.set_title(f"team on ROS: {title}")
    if metrics:
        x = [m["episodes_seen"] for m in metrics]
        names = list(metrics[-1].get("needs_w", {}))
        for n in names:
            ax2.plot(x, [m.get("needs_w", {}).get(n, np.nan) for m in metrics], label=f"w_{n}")
        ax2.legend(loc="upper left", fontsize=8)
    ax2.set_xlabel("episodes")
    ax2.set_ylabel("mean needs weight")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def render_gif(checkpoint: str, scenario: str, seed: int, path: Path, max_frames: int = 200) -> Path:
    """One greedy episode with the checkpoint's policy (heuristic team if none), as a GIF."""
    import numpy as np
    import sim
    env = sim.make_env(scenario, seed=seed)
    env.reset(seed=seed)
    actor = None
    if checkpoint and Path(checkpoint).exists():
        from ivrl_ros.learning.acting import Actor
        actor = Actor.from_checkpoint(checkpoint)
    policy = None if actor is not None else sim.heuristic_policy(scenario)
    n = env.n_agents
    h = actor.initial_hidden(n) if actor is not None else None
    frames = [env.render_frame()]
    done = False
    while not done and len(frames) < max_frames:
        if actor is not None:
            a, _, h = actor.act(env.get_obs(), env.get_avail_actions(), np.arange(n), h, greedy=True)
        else:
            a = policy(env)
        _, done, _ = env.step(a)
        frames.append(env.render_frame())
    from sim.render import save_gif
    save_gif(frames, path, fps=12)
    return path


def main(argv=None) -> int:
    a = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    return Team(a).main()


if __name__ == "__main__":
    raise SystemExit(main())

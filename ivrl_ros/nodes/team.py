"""team: bring up a whole team on loopback (arena_node + one agent_node per robot + central_trainer).

    python -m ivrl_ros.nodes.team --scenario heterogeneous_melee --duration 120
    python -m ivrl_ros.nodes.team --arenas 2   # two arenas, each with its robots, one trainer

Starts every node as its own process group (ROS 2 ``launch`` is not available here), supervises
them (a crashed agent is restarted and rejoins with the latched weights; a crashed trainer is
restarted with ``resume``; a crashed arena continues numbering episodes), prints progress
(episodes, win rate, policy version, mean needs weights, steps/s), stops after ``--duration``
seconds or ``--episodes`` episodes or on Ctrl-C (SIGINT forwarded to every process group), then
writes the run's report (``ivrl_ros.learning.team_report``: episodes CSV, metrics, learning
curve PNG, GIF of one greedy episode with the final policy).

Arguments are checked before anything starts (an unknown scenario or algorithm: one line with a
did-you-mean hint, exit code 2). The control channel is authenticated by default: every node gets
the same ``weights_key_file`` (``--weights-key-file``, else ``$IVRL_WEIGHTS_KEY_FILE``, else a
fresh key in ``<run-dir>/weights.key``; ``--no-key`` opts out). A node that exhausts
``--max-restarts`` stops the team with the end of its log and exit code 1.

Options that set a node parameter (``--scenario``, ``--mode``, ``--step-timeout``, ...) are built
from the nodes' ``PARAMS`` (:data:`FORWARDED`, in ``team_options``): same name, default and help
as the parameter.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path

from ivrl_ros.learning import team_report
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import procs, qos, team_checks
from ivrl_ros.nodes.cli import key_from
from ivrl_ros.nodes.team_options import (  # noqa: F401 (the team's options, re-exported)
    CONFIG_NODES,
    FORWARDED,
    NODES,
    Forward,
    NodeKind,
    build_parser,
    forwarded_table,
    ros_value,
)

#: a node that fails within CRASH_LOOP_S seconds of its start CRASH_LOOPS times in a row is
#: crash-looping: the team exits 1 with its reason even if --duration ends first
CRASH_LOOP_S, CRASH_LOOPS = 60.0, 2


class Team:
    """Starts the team's node processes, restarts the ones that exit, follows progress."""

    def __init__(self, a: argparse.Namespace):
        import sim

        self.a = a
        self.run = Path(a.run_dir)
        (self.run / "logs").mkdir(parents=True, exist_ok=True)
        env = sim.make_env(a.scenario, seed=0)
        self.env_info = env.get_env_info()
        env.close()
        self.names = list(self.env_info["agent_names"])
        # the control channel is authenticated by default: one key for every node it starts
        a.weights_key_file = team_checks.run_key_file(a, self.run)
        self.key = key_from(a.weights_key_file)  # as the nodes read it ('': $IVRL_..., none)
        # the worlds (contract): '' = the one arena at the root, else /arena_0 ... /arena_<N-1>
        self.worlds = [""] if a.arenas == 1 else [f"/arena_{k}" for k in range(a.arenas)]
        # node name (its log file's name) -> (kind, world, robot)
        self.nodes: dict[str, tuple[str, str, str]] = {"trainer": ("trainer", "", "")}
        for w in self.worlds:
            label = w.strip("/") + "." if w else ""
            self.nodes.update({f"{label}{r}": ("agent", w, r) for r in self.names})
            self.nodes[f"{label}arena"] = ("arena", w, "")
        if a.domain_id is None:
            a.domain_id = int(os.environ.get("ROS_DOMAIN_ID") or procs.claim_domain_id())
        self.env = procs.ros_env(a.domain_id)
        os.environ.update(
            {k: self.env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
        )
        os.environ.pop("ROS_LOCALHOST_ONLY", None)
        self.ckpt = self.run / "checkpoint.pt"
        self.procs: dict[str, object] = {}
        self.recorder = None  # ivrl_record's process (--record); not supervised, stopped last
        self.restarts: dict[str, int] = {}
        self.last_episode = {w: -1 for w in self.worlds}  # per arena: a restart continues
        self.episodes: list[dict] = []
        self.metrics: list[dict] = []
        self.stop_requested = False
        self.failed = False
        self.bad_events = 0
        self.started: dict[str, float] = {}  # node -> when its current process started
        self.quick_failures: dict[str, int] = {}  # node -> consecutive failures soon after start
        self.counted_at_end: set[str] = set()

    # -- processes ---------------------------------------------------------------------------
    def _params_file(self, name: str) -> list[str]:
        """``--params-file <config-dir>/<name>.yaml``, if that file exists."""
        f = Path(self.a.config_dir) / f"{name}.yaml"
        return ["--params-file", str(f)] if f.exists() else []

    def cmd(self, name: str, resume: bool = False) -> list[str]:
        """The command line of node ``name`` (a key of ``self.nodes``: "trainer", an arena's
        "arena" / "arena_k.arena" or a robot's agent "ugv_0" / "arena_k.ugv_0")."""
        kind, world, robot = self.nodes[name]
        values = dict(vars(self.a), resume=resume)  # a restarted trainer always resumes
        if kind == "arena":
            values["seed"] = self.a.seed + self.worlds.index(world)
        params = [
            f"{f.name}:={ros_value(values[f.name])}"
            for f in FORWARDED
            if kind in f.nodes and values[f.name] != ""
        ]  # "" = leave the YAML's value
        if kind == "arena":
            params += [
                f"first_episode:={self.last_episode[world] + 1}",
                f"wait_for_trainer:={ros_value(not self.a.no_trainer)}",
                f"wait_for_recorder:={ros_value(bool(self.a.record))}",
            ]
        elif kind == "trainer":
            params += [f"checkpoint_path:={self.ckpt}"]
            if len(self.worlds) > 1:
                params += [f"arenas:={' '.join(self.worlds)}"]
        ns = (
            ["-r", f"__ns:={world}/{robot}"]
            if kind == "agent"
            else ["-r", f"__ns:={world}"]
            if world
            else []
        )
        return procs.module_cmd(
            NODES[kind].executable,
            "--ros-args",
            *ns,
            *self._params_file(NODES[kind].params_file),
            *[arg for q in params for arg in ("-p", q)],
        )

    def start(self, name: str, resume: bool = False) -> None:
        """Start node ``name`` in its own process group; record every node's pid."""
        self.procs[name] = procs.spawn(
            self.cmd(name, resume), self.env, self.run / "logs" / f"{name}.log"
        )
        self.started[name] = time.monotonic()
        tmp = self.run / ".pids.json.tmp"
        tmp.write_text(json.dumps({k: p.pid for k, p in self.procs.items()}))
        os.replace(tmp, self.run / "pids.json")  # process ids (= group ids) of the nodes

    def start_recorder(self, probe) -> None:
        """``ivrl_record`` into <run-dir>/bag, subscribed to the team's topics before any node
        starts (waits until its reader of /arena/step is in the graph); the arenas then wait
        for its ``/recorder/ready`` (``wait_for_recorder``) before their first episode."""
        bag = self.run / "bag"
        without_trainer = ["--ready-without", "^/trainer/"] if self.a.no_trainer else []
        self.recorder = procs.spawn(
            procs.module_cmd(
                "recorder",
                "-o",
                str(bag),
                "--scenario",
                self.a.scenario,
                "--mode",
                self.a.mode,
                "--worlds",
                " ".join(self.worlds),
                *without_trainer,
            ),
            self.env,
            self.run / "logs" / "recorder.log",
        )
        deadline = time.monotonic() + 60.0
        while probe.node.count_subscribers(tc.world_topic(self.worlds[-1], tc.ARENA_STEP)) == 0:
            if self.recorder.poll() is not None or time.monotonic() > deadline:
                raise SystemExit(
                    f"team: ivrl_record did not start (log {self.run / 'logs' / 'recorder.log'})"
                )
            probe.executor.spin_once(timeout_sec=0.05)
        print(f"[team] recording every team topic to {bag}", flush=True)

    def start_all(self) -> None:
        """Trainer first (it latches the weights), then each arena's agents, then the arena."""
        if not self.a.no_trainer:
            self.start("trainer", resume=self.a.resume)
        for name, (kind, _, _) in self.nodes.items():
            if kind == "agent":
                self.start(name)
        for name, (kind, _, _) in self.nodes.items():
            if kind == "arena":
                self.start(name)

    def supervise(self) -> None:
        """Restart nodes that exited (the trainer with resume), up to ``--max-restarts``."""
        for name, p in list(self.procs.items()):
            rc = p.poll()
            if rc is None or self.stop_requested:
                continue
            if (
                self.nodes[name][0] == "arena"
                and self.a.episodes
                and len(self.episodes) >= self.a.episodes
            ):
                continue
            self.restarts[name] = self.restarts.get(name, 0) + 1
            self.count_failure(name, rc)
            if self.restarts[name] > self.a.max_restarts:
                self.give_up(
                    name, f"exited with code {rc} again; {self.a.max_restarts} restarts used up"
                )
                return
            print(
                f"[team] {name} exited with code {rc}; restarting "
                f"(restart {self.restarts[name]}, log {self.run / 'logs' / (name + '.log')})",
                flush=True,
            )
            self.start(name, resume=(name == "trainer"))

    def give_up(self, name: str, why: str) -> None:
        """Stop the team with exit code 1, printing why and the end of ``name``'s log."""
        log = self.run / "logs" / f"{name}.log"
        print(f"[team] {name} gave up: {why}; stopping the team. The end of its log ({log}):")
        for line in team_checks.log_tail(log):
            print(f"[team]   {line}")
        sys.stdout.flush()
        self.failed = True
        self.stop_requested = True

    def count_failure(self, name: str, rc: int) -> None:
        """A failure soon after its start, again and again, is a crash loop (not a kill)."""
        quick = rc != 0 and time.monotonic() - self.started[name] < CRASH_LOOP_S
        self.quick_failures[name] = self.quick_failures.get(name, 0) + 1 if quick else 0

    def crash_looping(self) -> str | None:
        """A node whose last :data:`CRASH_LOOPS` runs each failed within CRASH_LOOP_S of its
        start (the run ends while it is still crash-looping), if any; a run that already
        failed but was not restarted yet counts too."""
        for name, p in self.procs.items():
            rc = p.poll()
            if rc is not None and name not in self.counted_at_end:
                self.counted_at_end.add(name)
                self.count_failure(name, rc)
        return next((n for n, k in self.quick_failures.items() if k >= CRASH_LOOPS), None)

    # -- progress ----------------------------------------------------------------------------
    def on_episode(self, msg, world: str = "") -> None:
        """An arena episode event: keep the ends, follow each arena's episode numbers (with the
        run's key, only the arena's signed events count)."""
        try:
            ev = tc.decode_episode_event(msg, self.key)
        except tc.ContractError as e:
            self.bad_events += 1
            if self.bad_events == 1:
                print(f"[team] ignored an episode event on {world or '/'}arena: {e}", flush=True)
            return
        if ev["event"] == "end":
            ev["t"] = time.monotonic() - self.t0
            ev["arena"] = world
            self.episodes.append(ev)
            self.last_episode[world] = max(self.last_episode[world], int(ev["episode"]))
        elif ev.get("event") == "start":
            self.last_episode[world] = max(self.last_episode[world], int(ev["episode"]) - 1)

    def on_metrics(self, msg) -> None:
        """A trainer metrics line, stamped with the team's clock and episode count."""
        try:
            m = tc.decode_json(msg, "metrics")
        except tc.ContractError:
            return
        m["t"] = time.monotonic() - self.t0
        m["episodes_seen"] = len(self.episodes)
        self.metrics.append(m)

    def progress(self) -> str:
        """The progress line printed every ``--progress-every`` seconds."""
        return team_report.progress_line(
            self.episodes, self.metrics, time.monotonic() - self.t0, sum(self.restarts.values())
        )

    def done(self) -> bool:
        """Stop requested, enough episodes, or ``--duration`` passed."""
        a = self.a
        if self.stop_requested:
            return True
        if a.episodes and len(self.episodes) >= a.episodes:
            return True
        return a.duration > 0 and time.monotonic() - self.t0 >= a.duration

    # -- main --------------------------------------------------------------------------------
    def main(self) -> int:
        """Run the team until done, stop every process group, write the report; exit code."""
        from std_msgs.msg import String

        from ivrl_ros.nodes.probe import Probe

        def on_sigint(signum, frame):
            if self.stop_requested:  # second Ctrl-C: no more waiting
                for p in self.procs.values():
                    procs.signal_group(p, signal.SIGKILL)
                raise SystemExit(130)
            self.stop_requested = True

        signal.signal(signal.SIGINT, on_sigint)
        signal.signal(signal.SIGTERM, on_sigint)

        arenas = (
            f"{len(self.worlds)} arenas ({', '.join(self.worlds)}) of "
            if len(self.worlds) > 1
            else ""
        )
        print(
            f"[team] {self.a.scenario}: {arenas}{len(self.names)} robots "
            f"({', '.join(self.names)}), mode {self.a.mode}, ROS_DOMAIN_ID={self.a.domain_id}, "
            f"run dir {self.run}",
            flush=True,
        )
        probe = Probe("team")
        for w in self.worlds:
            probe.listen(
                tc.world_topic(w, tc.ARENA_EPISODE),
                String,
                qos.EVENTS_HISTORY_QOS,  # the events published before discovery matched us too
                lambda m, w=w: self.on_episode(m, w),
            )
        probe.listen(tc.TRAINER_METRICS, String, qos.EVENTS_HISTORY_QOS, self.on_metrics)
        if self.a.record:
            self.start_recorder(probe)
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
            looping = self.crash_looping()
            if looping is not None and not self.failed:  # the time ran out before its budget
                self.give_up(
                    looping,
                    f"crash-looping: its last {self.quick_failures[looping]} runs each failed "
                    f"within {CRASH_LOOP_S:g} s of starting",
                )
        finally:
            print(self.progress(), flush=True)
            print("[team] stopping (SIGINT to every process group)", flush=True)
            codes = procs.stop(list(self.procs.values()), timeout=10.0)
            if self.recorder is not None:  # last: it records until every node has stopped
                procs.stop([self.recorder], timeout=20.0)
            probe.close()
            for (name, _), rc in zip(self.procs.items(), codes):
                if rc not in (0, -signal.SIGINT, 130):
                    print(f"[team] {name} exited with code {rc}", flush=True)
        self.write_outputs()
        return 1 if self.failed else 0

    def write_outputs(self) -> None:
        """The run's report; the GIF plays the final policy (the run's checkpoint)."""
        policy = self.a.checkpoint if self.a.no_trainer else str(self.ckpt)
        team_report.write_report(
            self.run,
            self.episodes,
            self.metrics,
            self.a.scenario,
            self.a.seed,
            policy,
            plot=not self.a.no_plot,
            gif=not self.a.no_gif,
            say=lambda line: print(line, flush=True),
        )


def main(argv=None) -> int:
    """``team`` executable."""
    a = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    team_checks.checked_or_exit(a)  # before anything starts
    return Team(a).main()


if __name__ == "__main__":
    raise SystemExit(main())

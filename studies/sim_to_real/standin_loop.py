"""The bridge deployment without ROS: ``standin_referee`` + ``standin_base`` + ``obs_bridge`` +
``agent_node``'s logic in one process, on one deterministic clock, so what the bridge loses with
slow bases can be split into the nodes' logic (reproduced here) and ROS timing (not here).

    PYTHONPATH=. python studies/sim_to_real/standin_loop.py RUN_DIR [RUN_DIR ...]
        [--accel 4 --turn 3 --tau 0.25] [--episodes 100] [--seed 777] [toggles]

Per episode e: ``MissionReferee(scenario, seed).reset(e)`` (the arena's episode e), one
``StandinBase`` per robot built as ``standin_base`` builds it, placed at the start pose (heading
0, as ``<robot>/initialpose`` sends it) with the episode's obstacles (``publish_obstacles``).
Each step: the bridge's world state (odometry positions, the referee's batteries and perceived
world), ``MissionObserver.observe``, greedy actions of the checkpoint's actor, the actions as
base commands (``agent_node``: ``cmd_vel`` = speed x move direction, else zero; ``standin_base``:
a known target's action is a goal, any other action cancels one), every base advanced ``dt`` s
in 0.05 s odometry chunks, then ``referee.tick``. The toggles change one piece of that logic
at a time (bisection); one row per (run, bases) in ``standin_loop.csv`` beside this file.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import torch
from rows import append

import sim
from ivrl_ros.learning.acting import Actor
from sim.actions import N_BASIC_ACTIONS
from sim.bridge_world import MissionObserver, WorldState, config_boxes
from sim.standin.motion import BaseParams, StandinBase, track
from sim.standin.referee import MissionReferee

HERE = Path(__file__).resolve().parent
OUT = HERE / "standin_loop.csv"
FIELDS = ["run", "bases", "episodes", "win_rate", "rescued_mean", "steps_mean"]
PRESETS = {(4.0, 3.0, 0.25): "default", (100.0, 30.0, 0.02): "agile", (100.0, 3.0, 0.25): "accel"}
ODOM_CHUNK = 0.05  # s: standin_base's 20 Hz odometry timer


class LoopBase(StandinBase):
    """A stand-in base whose goal following can drop the last-quarter-second slow-down, or hold
    the goal's velocity (as first computed in a step) for the whole step, as the arena does."""

    slowdown = True
    per_step = False
    keep_speed = False  # a wall or obstacle leaves the base's own speed as it was
    held: tuple[float, float] | None = None  # the goal velocity of this step (per_step)

    def _substep(self, h: float) -> None:
        if not self.keep_speed:
            return super()._substep(h)
        st = track(self.p, (self.vx, self.vy, self.v, self.heading), self._target_velocity(), h)
        self.vx, self.vy, self.v, self.w, self.heading = st
        nx, ny = self.x + self.vx * h, self.y + self.vy * h
        if self._free(nx, ny):
            self.x, self.y = nx, ny
        elif self._free(nx, self.y):  # slide along it at the speed the base still holds
            self.x = nx
        elif self._free(self.x, ny):
            self.y = ny

    def _target_velocity(self) -> tuple[float, float]:
        if self.per_step and self.goal is not None:
            if self.held is None:
                self.held = self._goal_velocity()
            return self.held
        return self._goal_velocity()

    def _goal_velocity(self) -> tuple[float, float]:
        if self.slowdown or self.goal is None or self.t - self.last_cmd > self.p.cmd_timeout:
            return super()._target_velocity()
        dx, dy = self.goal[0] - self.x, self.goal[1] - self.y
        d = math.hypot(dx, dy)
        if d < 1e-6:
            return 0.0, 0.0
        ux, uy = self._steer(dx / d, dy / d)
        s = self.p.max_speed
        return ux * s, uy * s


def make_bases(ref: MissionReferee, a: argparse.Namespace) -> list[LoopBase]:
    """One base per robot with the scenario's kinds, speeds, radii and map (``standin_base``)."""
    env = ref.env
    info = env.get_env_info()
    size = (env.arena.width, env.arena.height)
    boxes = np.array(config_boxes(env.config.world.obstacles)).reshape(-1, 4)
    out = []
    for i in range(env.n_agents):
        bp = BaseParams(
            info["agent_kinds"][i],
            float(env.units.speed[i]),
            float(env.units.radius[i]),
            max_accel=a.accel,
            max_turn_rate=a.turn,
            tau=a.tau,
            latency=a.latency,
        )
        b = LoopBase(bp, size, boxes, seed=i)
        b.slowdown, b.per_step, b.keep_speed = not a.no_slowdown, a.goal_per_step, a.keep_speed
        out.append(b)
    return out


def command(b: LoopBase, act: int, speed: float, targets: dict, a) -> None:
    """``agent_node``'s action + ``cmd_vel`` for one robot, as ``standin_base`` takes them
    (``StandinBase.take_action``); ``cmd_first``: the routing before its fix,
    the ``cmd_vel`` first and dropped while a goal is followed."""
    j = act - N_BASIC_ACTIONS
    goal = targets[j] if 0 <= j and j in targets else None
    if not a.cmd_first:
        return b.take_action(act, speed, goal)
    d = sim.move_direction(act)
    v = (0.0, 0.0) if d is None else (d[0] * speed, d[1] * speed)
    if not b.navigating:
        b.command_velocity(*v)
    if goal is not None:
        b.navigating = True
        b.command_goto(*goal)
    elif b.navigating:
        b.navigating = False
        b.command_goto(None)


class Scoring:
    """The referee as the replica's bridge sees it: its tick from the odometry (speeds, or the
    commanded motion with ``drain_commanded``) and its world after the last tick (the one before
    with ``stale_world``)."""

    def __init__(self, ref: MissionReferee, clock: Odometry, a) -> None:
        self.ref, self.clock, self.a = ref, clock, a
        self.seen = [ref.perceived()]
        self.commanded: np.ndarray | None = None  # this step's commanded motion (1 / 0)
        self.last = None  # the last TickResult

    def world(self) -> WorldState:
        """The referee's world the observations are built from."""
        return self.seen[-2] if self.a.stale_world and len(self.seen) > 1 else self.seen[-1]

    def tick(self) -> bool:
        """One referee tick now; True once the episode is over."""
        spd = self.commanded if self.a.drain_commanded else self.clock.speed
        self.last = self.ref.tick(self.clock.pos, spd)
        self.seen = [self.seen[-1], self.ref.perceived()]
        return self.last.done


def play_step(bases: list, clock: Odometry, dt: float, a, tick) -> bool:
    """Advance the bases one env step as the toggles say and call ``tick()`` (the referee's
    tick; True: the episode ended) at its phase: after the step, or ``tick_phase`` into it."""
    if a.odom_period:
        clock.step()
        return tick()
    if a.one_advance:
        for b in bases:
            b.advance(dt)
        clock.read()
        return tick()
    k = max(1, round(dt / ODOM_CHUNK))
    at = max(1, round(a.tick_phase * k))
    done = False
    for c in range(k):
        for b in bases:
            b.advance(dt / k)
        if c + 1 == at:
            clock.read()
            done = tick()
            if done:
                return True
    clock.read()
    return done


class Odometry:
    """What the bridge and the referee see of the bases: exact poses after every step, or (with
    ``period`` > 0) ``standin_base``'s timer: the bases advance only at its ticks, every
    ``period`` s of robot time on one clock across steps, and the poses and speeds read are
    those of the last tick (``rate`` 20 Hz wall x ``time_scale`` 4 in gap.py: 0.2 s)."""

    def __init__(self, bases: list, period: float, dt: float) -> None:
        self.bases, self.period, self.dt = bases, period, dt
        self.t = self.next_tick = 0.0
        self.read()

    def read(self) -> None:
        """Take the bases' poses and speeds now."""
        self.pos = np.array([(b.x, b.y) for b in self.bases])
        self.speed = np.array([math.hypot(b.vx, b.vy) for b in self.bases])

    def step(self) -> None:
        """One env step of robot time: every odometry tick in it advances and reads the bases."""
        end = self.t + self.dt
        while self.next_tick + self.period <= end + 1e-9:
            self.next_tick += self.period
            for b in self.bases:
                b.advance(self.period)
            self.read()
        self.t = end


def run_episode(e: int, actor: Actor, ref: MissionReferee, obs: MissionObserver, a) -> tuple:
    """(won, rescued, steps) of episode ``e`` through the replica."""
    start = ref.reset(e)
    bases = make_bases(ref, a)
    rng = np.random.default_rng(e)
    w0 = ref.perceived()
    for b, p in zip(bases, start):
        b.set_obstacles(w0.boxes)
        b.place(*p, float(rng.uniform(-math.pi, math.pi)) if a.random_heading else 0.0)
    n = ref.n_agents
    speeds = ref.env.units.speed[:n].tolist()
    h = actor.initial_hidden(n)
    ids = torch.arange(n)
    clock = Odometry(bases, a.odom_period, ref.dt)
    score = Scoring(ref, clock, a)
    while True:
        w = score.world()
        alive = w.battery > 0.0  # obs_bridge: a robot is alive while its battery is not empty
        ws = WorldState(
            clock.pos, w.battery, alive, w.targets, w.known, w.rescued, w.station, w.boxes
        )
        o, av = obs.observe(ws)
        with torch.no_grad():
            act, _, h2 = actor.act_torch(
                torch.from_numpy(o), torch.from_numpy(av).float(), ids, h, greedy=True
            )
        h = h2 if h.shape[1] else h
        acts = act.numpy().astype(int).tolist()
        dirs = obs.env._headings(acts)
        if a.arena_commands:  # the arena's commanded velocities (its own go-to and steering)
            for b, (dx, dy), s in zip(bases, dirs, speeds):
                b.command_velocity(dx * s, dy * s)
        else:
            wb = score.seen[0] if a.base_world_stale else w  # the world the bases resolve goals in
            pend = np.flatnonzero(wb.known & ~wb.rescued)
            targets = {int(j): tuple(wb.targets[j]) for j in pend}
            for i, b in enumerate(bases):
                command(b, acts[i], speeds[i], targets, a)
        for b in bases:
            b.held = None  # a new step: goal velocities are computed afresh
        # the arena's drain rule: moving = a nonzero commanded direction
        score.commanded = np.array([1.0 if abs(dx) + abs(dy) > 0 else 0.0 for dx, dy in dirs])
        if play_step(bases, clock, ref.dt, a, score.tick):
            return score.last.won, ref.rescued_count, ref.t


def label(a: argparse.Namespace) -> str:
    """The bases' name in the csv: the preset (or the limits) and the toggles on."""
    name = PRESETS.get((a.accel, a.turn, a.tau), f"a{a.accel:g}_t{a.turn:g}_u{a.tau:g}")
    name += f"+latency{a.latency:g}" if a.latency else ""
    name += f"+odom{a.odom_period:g}s" if a.odom_period else ""
    name += f"+tick_phase{a.tick_phase:g}" if a.tick_phase < 1.0 else ""
    for flag in TOGGLES:
        if getattr(a, flag):
            name += "+" + flag
    return name


TOGGLES = {
    "no_slowdown": "goals at full speed (no min(s, d/0.25) slow-down)",
    "cmd_first": "cmd_vel reaches the base before the action (stale setpoint on a cancel)",
    "one_advance": "advance each base dt in one call, not in 0.05 s odometry chunks",
    "goal_per_step": "a goal's velocity is computed once per step and held (the arena's go-to)",
    "drain_commanded": "the referee drains by commanded motion (the arena), not odometry speed",
    "random_heading": "start headings uniform (as the arena's base_motion), not 0",
    "arena_commands": "every robot gets the arena's commanded velocity (its go-to and steering)",
    "stale_world": "the referee's world (targets, batteries) one tick old in the observations",
    "keep_speed": "a wall or obstacle stops the base's motion, not its own speed (pymunk's "
    "contacts in the arena: it slides on along the free axis at the speed it holds)",
    "base_world_stale": "the bases resolve go-to targets in the world one tick old (a target "
    "discovered this tick is unknown to them: its go-to cancels the goal, the robot stops)",
}


def build_parser() -> argparse.ArgumentParser:
    """The replica's options (the bases' limits, the timing and the toggles)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders (their checkpoint.pt)")
    ap.add_argument("--accel", type=float, default=4.0, help="max_accel, m/s^2")
    ap.add_argument("--turn", type=float, default=3.0, help="max_turn_rate, rad/s")
    ap.add_argument("--tau", type=float, default=0.25, help="uav_tau, s")
    ap.add_argument("--latency", type=float, default=0.0, help="command latency, s")
    ap.add_argument(
        "--odom-period",
        type=float,
        default=0.0,
        help="robot s between standin_base's odometry ticks (0: exact poses every step)",
    )
    ap.add_argument(
        "--tick-phase",
        type=float,
        default=1.0,
        help="fraction of a step from the commands to the referee's tick (1: the arena's order; "
        "the rig's timers give any phase)",
    )
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=777)
    ap.add_argument("--no-write", action="store_true", help="print only, no csv row")
    for flag, text in TOGGLES.items():
        ap.add_argument("--" + flag.replace("_", "-"), action="store_true", help=text)
    return ap


def main() -> None:
    a = build_parser().parse_args()
    torch.set_num_threads(1)
    for run in a.runs:
        actor = Actor.from_checkpoint(run / "checkpoint.pt" if run.is_dir() else run)
        actor.seed(a.seed)
        scenario = actor.env_info["scenario"]
        ref, obs = MissionReferee(scenario, seed=a.seed), MissionObserver(scenario)
        res = np.array([run_episode(e, actor, ref, obs, a) for e in range(a.episodes)], float)
        row = {
            "run": run.name if run.is_dir() else run.parent.name,
            "bases": label(a),
            "episodes": a.episodes,
            "win_rate": round(float(res[:, 0].mean()), 4),
            "rescued_mean": round(float(res[:, 1].mean()), 3),
            "steps_mean": round(float(res[:, 2].mean()), 2),
        }
        if not a.no_write:
            append(OUT, FIELDS, row)
        print(f"[standin_loop] {row}", flush=True)


if __name__ == "__main__":
    main()

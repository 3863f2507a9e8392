"""Domain randomisation for the way to robots: what a real robot's perception and actuation
vary, as a scenario option (the ``robustness`` block of a scenario config, or
``env_overrides.robustness.*`` in a training config), so a policy can be trained robust to it.

- ``obs_pos_noise`` (m): every robot's position, in every observation, is perturbed by
  N(0, sigma^2) per axis, drawn each step and shared by all observers (what noisy odometry
  gives ``obs_bridge``); the physics, the rules, the global state and the action mask keep the
  true positions.
- ``action_repeat`` (probability): a robot's previous action is applied instead of its new one
  (command latency, a lost or late message), where that action is still available.
- ``base_motion``: robots move as the stand-in bases do (``sim.standin.motion.track``: a UGV
  turns at most 3 rad/s and drives along its heading, a UAV lags its setpoint by 0.25 s, both
  accelerate at most 4 m/s^2) instead of at their commanded velocity; the arena's physics then
  moves them at the velocity that gives (walls and obstacles stay pymunk's). Headings start
  uniform. ``motion_jitter`` scales each robot's limits by U[1 - j, 1 + j] per episode.
- ``standin_bases``: the robots are ``standin_base``'s own bases (``sim.standin.motion
  .StandinBase``, in place of pymunk's bodies): ``cmd_vel`` as ``agent_node`` publishes it, a
  go-to action as a navigation goal the base follows itself (re-steered every 0.02 s, slowing
  at the end), a stop at a wall or obstacle, headings starting at 0 (``initialpose``); the
  deployment's motion with no ROS in the loop. ``motion_jitter`` applies to it too.

The mission scenarios have it (what ``obs_bridge`` observes). The draws come from a generator of
their own, seeded at each episode's start from the episode's, so an episode stays a function of
its seed and the options (a VecEnv's env is bit-identical to ``sim.make_env``'s); with both
options 0 nothing is drawn and nothing changes.
"""

from __future__ import annotations

import math

import numpy as np

from sim.actions import N_BASIC_ACTIONS
from sim.standin.motion import BaseParams, StandinBase, track

#: s per integration step of the bases in the arena: within ~0.04 m a step of the stand-in's
#: own 0.02 s (a UGV's turn round, a UAV's lag) at 2/5 of its cost
ARENA_SUBSTEP = 0.05


def begin_episode(env, rb) -> None:
    """Seed the episode's randomisation generator from the episode's own (at its start) and
    draw the first observation's noise."""
    env._dr_rng = np.random.default_rng(int(env.rng.integers(2**62)))
    draw_obs_noise(env, rb)
    if rb.base_motion or rb.standin_bases:
        begin_motion(env, rb)


def begin_motion(env, rb) -> None:
    """This episode's bases: the limits (jittered per robot) and a state at rest, heading drawn."""
    A, kinds = env.n_agents, env.agent_kinds
    j = env._dr_rng.uniform(1.0 - rb.motion_jitter, 1.0 + rb.motion_jitter, size=(A, 3))
    heading = env._dr_rng.uniform(-math.pi, math.pi, size=A).tolist()
    env._bases = [
        BaseParams(
            kinds[i],
            float(env.units.speed[i]),
            float(env.units.radius[i]),
            max_accel=BaseParams.max_accel * j[i, 0],  # the class attributes are the defaults
            max_turn_rate=BaseParams.max_turn_rate * j[i, 1],
            tau=BaseParams.tau * j[i, 2],
        )
        for i in range(A)
    ]
    env._motion = [(0.0, 0.0, 0.0, h) for h in heading]
    if rb.standin_bases:
        size, boxes = (env.arena.width, env.arena.height), env.arena.boxes
        env._standin = [StandinBase(p, size, boxes) for p in env._bases]
        for b, (x, y) in zip(env._standin, env.pos.tolist()):
            b.place(x, y, 0.0)


def standin_step(env, actions: list, alive: list) -> np.ndarray:
    """One step of ``standin_bases``: each live robot's action as ``agent_node`` and
    ``standin_base`` turn it into commands (a move's ``cmd_vel`` at the robot's top speed, a
    go-to's goal; anything else cancels a goal and sets zero), every base advanced ``dt``; the
    new positions (A, 2), written into the arena's bodies too."""
    targets = env.targets.tolist()
    for b, a, ok, speed in zip(env._standin, actions, alive, env._speed_list):
        a = a if ok else 0  # the dead: the no-op (no goal, zero cmd_vel)
        j = a - N_BASIC_ACTIONS
        b.take_action(a, speed, tuple(targets[j]) if j >= 0 else None)
        b.advance(env.dt)
    pos = np.array([(b.x, b.y) for b in env._standin])
    env.arena.set_positions(pos)
    return pos


def base_velocities(env, vel: list) -> list:
    """The velocity each robot's base achieves over the step toward its commanded one (its mean
    over the step, what the physics then moves it at); the bases' states advance."""
    dt = float(env.dt)
    n = max(1, math.ceil(dt / ARENA_SUBSTEP - 1e-9))
    h = dt / n
    out = []
    for i, (p, target) in enumerate(zip(env._bases, vel)):
        vx, vy, v, heading = env._motion[i]
        sx = sy = 0.0
        for _ in range(n):
            vx, vy, v, _, heading = track(p, (vx, vy, v, heading), target, h)
            sx, sy = sx + vx, sy + vy
        env._motion[i] = (vx, vy, v, heading)
        out.append((sx / n, sy / n))
    return out


def applied_actions(env, actions: np.ndarray, rb) -> np.ndarray:
    """``actions`` with robot i's last action instead where a draw falls below
    ``action_repeat`` and that action is still available to it (the env's mask of the state
    the actions answer); draws every step, so the draws never depend on the policy."""
    A, last = actions.shape[0], env.last_actions
    repeat = env._dr_rng.random(A) < rb.action_repeat
    ok = env.get_avail_actions()[np.arange(A), last].astype(bool)
    return np.where(repeat & ok, last, actions)


def draw_obs_noise(env, rb) -> None:
    """This step's position noise (A, 2), drawn whether or not the observation is asked for."""
    env._obs_noise = env._dr_rng.normal(0.0, rb.obs_pos_noise, size=env.pos.shape)


def noisy_observation(env) -> np.ndarray:
    """The env's observation computed by its own code from the perturbed positions; the true
    ones are restored after (and the mask is cached from them first)."""
    env.get_avail_actions()
    true = env.pos
    env.pos = true + env._obs_noise
    env._refresh()
    obs = env._observe()
    env.pos = true
    env._refresh()
    return obs

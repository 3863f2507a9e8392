"""Domain randomisation for the way to robots: what a real robot's perception and actuation
vary, as a scenario option (the ``robustness`` block of a scenario config, or
``env_overrides.robustness.*`` in a training config), so a policy can be trained robust to it.

- ``obs_pos_noise`` (m): every robot's position, in every observation, is perturbed by
  N(0, sigma^2) per axis, drawn each step and shared by all observers (what noisy odometry
  gives ``obs_bridge``); the physics, the rules, the global state and the action mask keep the
  true positions.
- ``action_repeat`` (probability): a robot's previous action is applied instead of its new one
  (command latency, a lost or late message), where that action is still available.

The mission scenarios have it (what ``obs_bridge`` observes). The draws come from a generator of
their own, seeded at each episode's start from the episode's, so an episode stays a function of
its seed and the options (a VecEnv's env is bit-identical to ``sim.make_env``'s); with both
options 0 nothing is drawn and nothing changes.
"""

from __future__ import annotations

import numpy as np


def begin_episode(env, rb) -> None:
    """Seed the episode's randomisation generator from the episode's own (at its start) and
    draw the first observation's noise."""
    env._dr_rng = np.random.default_rng(int(env.rng.integers(2**62)))
    draw_obs_noise(env, rb)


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

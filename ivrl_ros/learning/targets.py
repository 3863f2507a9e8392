"""Critic targets y_t (Eq. y_t) on padded batches of episodes, and the masking idiom.

Shapes (B episodes, T padded steps, any trailing dims ``*`` e.g. agents, categories):

* ``rewards``    (B, T, *)     reward of step t
* ``values``     (B, T + 1, *) value of the observation/state *before* step t; index T_ep (the
  episode's length) holds the value of the final observation, used to bootstrap a time-limit
  truncation
* ``terminated`` (B, T)        1 where step t ended the episode by a terminal outcome (win/loss):
  nothing is bootstrapped across it
* ``mask``       (B, T)        1 for real steps (t < T_ep), 0 for padding

An episode that ended by the time limit has ``terminated = 0`` on its last step, so its return
bootstraps from V(s_T_ep), the value of its final state. Targets of padded steps are just
``values[:, t]`` and must be masked out of every loss with :func:`masked_mean`.
"""

from __future__ import annotations

import torch


def _expand(x: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    """(B, T) -> (B, T, 1, ...) broadcastable against ``like`` (B, T, *)."""
    return x.reshape(x.shape + (1,) * (like.dim() - x.dim())).to(like.dtype)


def td_lambda_returns(
    rewards: torch.Tensor,
    values: torch.Tensor,
    terminated: torch.Tensor,
    mask: torch.Tensor,
    gamma: float,
    lam: float,
) -> torch.Tensor:
    """TD(lambda) returns G_t = r_t + gamma (1 - term_t) [(1 - lam) V_{t+1} + lam G_{t+1}].

    lam = 1 gives the Monte-Carlo return (bootstrapped only at a truncation); lam = 0 the 1-step
    TD target. Returns (B, T, *).
    """
    T = rewards.shape[1]
    term, m = _expand(terminated, rewards), _expand(mask, rewards)
    out = torch.empty_like(rewards)
    # the step-independent factors for all t at once (the same float operations as per step)
    v_rest = (1.0 - lam) * values  # (1 - lam) V_{t+1}
    disc = gamma * (1.0 - term)  # gamma (1 - term_t)
    pad = (1.0 - m) * values[:, :T]  # padding keeps V_t
    g = values[:, T]
    for t in range(T - 1, -1, -1):
        g = m[:, t] * (rewards[:, t] + disc[:, t] * (v_rest[:, t + 1] + lam * g)) + pad[:, t]
        out[:, t] = g
    return out


def nstep_returns(
    rewards: torch.Tensor,
    values: torch.Tensor,
    terminated: torch.Tensor,
    mask: torch.Tensor,
    gamma: float,
    n: int,
) -> torch.Tensor:
    """n-step returns y_t = sum_{j<k} gamma^j r_{t+j} + gamma^k V(s_{t+k})  # Eq. (y_t)

    with k = min(n, steps left); no bootstrap when a terminal step comes first, bootstrap from the
    final state's value when the episode was truncated before t + n. Returns (B, T, *).
    """
    B, T = rewards.shape[:2]
    term = _expand(terminated, rewards).expand_as(rewards)
    m = _expand(mask, rewards).expand_as(rewards)
    pad_shape = (B, n) + rewards.shape[2:]
    zeros = rewards.new_zeros(pad_shape)
    r_p = torch.cat([rewards, zeros], 1)
    m_p = torch.cat([m, zeros], 1)
    t_p = torch.cat([term, zeros], 1)
    v_p = (
        torch.cat([values, rewards.new_zeros((B, n - 1) + rewards.shape[2:])], 1)
        if n > 1
        else values
    )
    acc = torch.zeros_like(rewards)
    active = torch.ones_like(rewards)
    disc = 1.0
    for j in range(n):
        valid = m_p[:, j : j + T]
        acc = acc + active * valid * disc * r_p[:, j : j + T]
        # the episode ended (time limit / end of data) before t + j: bootstrap from V(s_{t+j})
        acc = acc + active * (1.0 - valid) * disc * v_p[:, j : j + T]
        active = active * valid * (1.0 - t_p[:, j : j + T])
        disc *= gamma
    acc = acc + active * disc * v_p[:, n : n + T]
    return acc


def compute_targets(
    kind: str, rewards, values, terminated, mask, gamma: float, n_step: int, lam: float
) -> torch.Tensor:
    if kind == "nstep":
        return nstep_returns(rewards, values, terminated, mask, gamma, n_step)
    if kind == "td_lambda":
        return td_lambda_returns(rewards, values, terminated, mask, gamma, lam)
    raise ValueError(f"unknown target {kind!r}")


def masked_mean(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of x over the entries where mask = 1 (mask broadcast over trailing dims of x)."""
    m = _expand(mask, x).expand_as(x)
    return (x * m).sum() / m.sum().clamp_min(1.0)


def vtrace_returns(
    rewards: torch.Tensor,
    values: torch.Tensor,
    terminated: torch.Tensor,
    mask: torch.Tensor,
    gamma: float,
    lam: float,
    log_rho: torch.Tensor,
    rho_bar: float = 1.0,
    c_bar: float = 1.0,
) -> tuple[torch.Tensor, torch.Tensor]:
    """V-trace targets (Espeholt et al. 2018) for data acted by a behaviour policy mu:

        v_t - V_t = rho_t d_t + gamma (1 - term_t) c_t (v_{t+1} - V_{t+1}),
        d_t = r_t + gamma (1 - term_t) V_{t+1} - V_t,
        rho_t = min(rho_bar, pi_t / mu_t),   c_t = lam min(c_bar, pi_t / mu_t)

    ``log_rho`` (B, T) = log pi_t - log mu_t of the joint action (the sum over robots). With
    pi = mu (log_rho = 0, rho_bar and c_bar >= 1) this is exactly :func:`td_lambda_returns`.
    Layout and masks as in the module docstring. Returns (v (B, T, *), clipped rho (B, T, *))."""
    T = rewards.shape[1]
    term, m = _expand(terminated, rewards), _expand(mask, rewards)
    ratio = _expand(torch.exp(log_rho), rewards)
    rho = torch.clamp(ratio, max=rho_bar)
    c = lam * torch.clamp(ratio, max=c_bar)
    cont = gamma * (1.0 - term)
    d = rewards + cont * values[:, 1 : T + 1] - values[:, :T]  # every step at once
    # the recursion diff_t = a_t + b_t diff_{t+1}, only its two products left in the loop
    a, b = m * rho * d, m * cont * c
    diffs = torch.empty_like(rewards)
    diff = torch.zeros_like(values[:, T])  # v_{t+1} - V_{t+1} beyond the data
    for t in range(T - 1, -1, -1):
        diff = a[:, t] + b[:, t] * diff
        diffs[:, t] = diff
    return values[:, :T] + diffs, rho.expand_as(rewards)

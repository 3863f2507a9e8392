"""Action and needs-weight selection from a policy step's outputs (numpy only, no torch).

Both agent backends (torch :class:`~ivrl_ros.learning.acting.Actor`, ONNX Runtime
:class:`~ivrl_ros.learning.deploy.onnx_policy.OnnxPolicy`) evaluate the same network step
(preprocessing, trunks, action masking, softmax, needs head) into :class:`StepOutputs`; what
is done with those outputs (greedy or sampled action, mean or sampled needs weights, the output
checks) is this module, once, for both:

    out = policy.step(obs, avail, agent_ids, h)     # either backend
    actions, needs_w = select(out, greedy, rng)
    check_outputs(actions, needs_w, avail, out.hidden)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class PolicyOutputError(ValueError):
    """The networks produced unusable outputs (non-finite probabilities, an unavailable action,
    needs weights off the simplex): nothing may be acted on or published."""


@dataclass(frozen=True)
class StepOutputs:
    """One network step for n agents (float32 numpy arrays).

    ``logits``: masked action logits (n, A) (unavailable actions at -1e10); ``probs``: their
    softmax (n, A); ``needs_mean``: the needs weights (n, K) on the simplex; ``hidden``: the new recurrent state (n, H) (H = 0 without a GRU).
    """

    logits: np.ndarray
    probs: np.ndarray
    needs_mean: np.ndarray
    hidden: np.ndarray
    epsilon: float | None = None
    """value learners (``action_selection: epsilon_greedy``): the exploration rate, the logits
    then being Q-values; None: sample ``probs``"""


def select(
    out: StepOutputs, greedy: bool, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """-> actions int64 (n,), needs weights float32 (n, K).

    Greedy: the argmax action and the mean needs weights. With ``epsilon`` (value learners):
    a uniform available action with probability epsilon, else the argmax. Otherwise an action drawn from
    ``probs`` (inverse CDF of one uniform per row: masked actions have probability 0 and are
    never drawn); the needs weights are deterministic either way.
    """
    if greedy:
        return out.logits.argmax(-1).astype(np.int64), out.needs_mean
    if out.epsilon is not None:  # epsilon-greedy over Q (value learners)
        if not np.isfinite(out.logits).all():
            raise PolicyOutputError("Q-values are not finite (NaN/inf)")
        avail = out.logits > -1e9  # masked: -1e10
        uniform = np.argmax(rng.random(avail.shape) * avail, -1)
        explore = rng.random(avail.shape[0]) < out.epsilon
        return np.where(explore, uniform, out.logits.argmax(-1)).astype(np.int64), out.needs_mean
    if not np.isfinite(out.probs).all():
        raise PolicyOutputError("policy probabilities are not finite (NaN/inf)")
    cdf = np.cumsum(out.probs, axis=-1, dtype=np.float64)  # [n, A]
    u = rng.random(cdf.shape[0]) * cdf[:, -1]  # [n]
    actions = np.minimum((cdf <= u[:, None]).sum(-1), cdf.shape[1] - 1).astype(np.int64)
    return actions, out.needs_mean


def behaviour_log_prob(out: StepOutputs, actions: np.ndarray, greedy: bool) -> np.ndarray:
    """log mu(a | o) (n,) of the chosen ``actions`` under the distribution :func:`select` drew
    them from: 0 for greedy (deterministic), log(1 - eps + eps / |avail|) or log(eps / |avail|)
    for epsilon-greedy, log probs[a] when sampling. What the learner's V-trace divides by."""
    a = np.asarray(actions).reshape(-1)
    rows = np.arange(a.size)
    if greedy:
        return np.zeros(a.size, np.float32)
    if out.epsilon is not None:
        n_avail = (out.logits > -1e9).sum(-1)
        p = out.epsilon / n_avail + (1.0 - out.epsilon) * (a == out.logits.argmax(-1))
    else:
        p = out.probs[rows, a]
    return np.log(np.maximum(p, 1e-30)).astype(np.float32)


def check_outputs(
    actions: np.ndarray,
    needs_w: np.ndarray,
    avail: np.ndarray,
    hidden: np.ndarray | None = None,
    tol: float = 1e-3,
) -> None:
    """Raise :class:`PolicyOutputError` unless every action is available, every needs-weights
    row is finite, non-negative and sums to 1 (within ``tol``) and the hidden state (if given)
    is finite. actions (n,), needs_w (n, K), avail (n, A)."""
    actions = np.asarray(actions).reshape(-1)
    needs_w, avail = np.asarray(needs_w), np.asarray(avail)
    if not np.isfinite(needs_w).all():
        raise PolicyOutputError("needs weights are not finite (NaN/inf)")
    if (needs_w < 0).any() or (np.abs(needs_w.sum(-1) - 1) > tol).any():
        raise PolicyOutputError(f"needs weights are off the simplex: {needs_w.tolist()}")
    in_range = bool(((actions >= 0) & (actions < avail.shape[-1])).all())
    if not in_range or not (avail[np.arange(actions.size), actions] > 0).all():
        raise PolicyOutputError(
            f"policy chose unavailable actions {actions.tolist()} (non-finite logits)"
        )
    if hidden is not None and not np.isfinite(hidden).all():
        raise PolicyOutputError("hidden state is not finite (NaN/inf)")

"""The learners, one module each, and their registry (learner key -> class):

* ``ivdac``  IVDAC-mix / IVDAC-sum, the fixed characters and VDAC (no needs): the centralised update
* ``ia2c``   IA2C, the paper's IAL: independent actor-critics, each robot its own critic V_i(o_i)
* ``coma``   COMA: a centralised critic Q(s, a), the counterfactual baseline (Foerster et al. 2018)
* ``value``  VDN / QMIX value learners: epsilon-greedy agents, an episode replay buffer, target
             networks, double-Q targets (Sunehag et al. 2018; Rashid et al. 2018)
* ``mappo``  MAPPO: clipped PPO, a centralised value V(s), value normalisation (Yu et al. 2022)

``common`` holds what they share (the optimiser, the baselines' gradient step, target networks).
A learner is built as ``LEARNERS[cfg.learner](actor, env_info, cfg)``: :func:`make_learner`.
"""

from __future__ import annotations

from typing import Any

from ..acting import Actor
from ..algo_config import AlgoConfig
from .coma import COMALearner
from .ia2c import IA2CLearner
from .ivdac import IVDACLearner
from .mappo import MAPPOLearner
from .value import ValueLearner

LEARNERS: dict[str, type] = {
    "ivdac": IVDACLearner,
    "vdac": IVDACLearner,  # the IVDAC update without needs
    "ia2c": IA2CLearner,
    "coma": COMALearner,
    "q": ValueLearner,
    "mappo": MAPPOLearner,
}
"""learner key (``AlgoConfig.learner``, the same keys as algo_config.ALGO_FAMILIES) -> class"""


def make_learner(actor: Actor, env_info: dict[str, Any], cfg: AlgoConfig):
    """The learner of ``cfg.learner`` for ``actor``."""
    if cfg.learner not in LEARNERS:
        raise ValueError(f"unknown learner {cfg.learner!r}; known: {sorted(LEARNERS)}")
    return LEARNERS[cfg.learner](actor, env_info, cfg)

"""Baseline learners beside IVDAC, in the same code (Actor, networks, targets, runner, Batch):

* ``ia2c``   IA2C, the paper's IAL: independent actor-critics, each robot its own critic V_i(o_i)
* ``coma``   COMA: a centralised critic Q(s, a) with the counterfactual baseline (Foerster et al. 2018)
* ``value``  VDN / QMIX value learners: epsilon-greedy agents, an episode replay buffer, target
             networks, double-Q targets (Sunehag et al. 2018; Rashid et al. 2018)
* ``mappo``  MAPPO: clipped PPO with a centralised value V(s) and value normalisation (Yu et al. 2022)

Importing this package registers them in ``learner.LEARNERS`` (``make_learner`` does it).
All of them learn from the extrinsic team reward (``needs: none``).
"""

from . import coma, ia2c, mappo, value

__all__ = ["coma", "ia2c", "mappo", "value"]

"""The centralised IVDAC update (IVDAC-sum / IVDAC-mix, and the VDAC / fixed-character baselines).

One on-policy update per batch of whole episodes. With V_i^vec the per-category utility values,
w_i the needs weights, u_i the utilities and s the global state:

    r_t    = sum_i w_i,t . u_i,t (+ beta * extrinsic)        # Eq. (reward)
    V_i    = w_i . V_i^vec(o_i)                              # Eq. (state_value_net)
    V_tot  = f_mix(V_1..V_n; s)  (sum or monotonic QMIX)     # Eq. (tot_state_value_net), (local_values)
    y_t    = n-step / TD(lambda) return bootstrapped from V_tot        # Eq. (y_t)
    L_V    = (y_t - V_tot(s_t))^2                            # Eq. (ivdac_sum_loss), (ivdac_mix_loss)
    A_t    = y_t - V_tot(s_t)   (detached, shared by all agents)       # Eq. (adv)
    L_pi   = -log pi(a_i|o_i) A_t                            # Eq. (action_grd)
    L_w    = -(w_i . A_i^vec),  A_i^vec = y_i^vec - V_i^vec  (detached) # Eq. (needs_grd)
             or, sampled weights, -log omega(w_i|o_i) A_t
    L_kl   = KL(w_i || p)  (optional, needs_kl_coef): keeps the weights near a character prior p
    L_cat  = (y_i^vec - V_i^vec)^2   per-category regression of per-category utility returns

VDAC baselines (needs='none'): one value per agent (K = 1), extrinsic team reward.
The needs weights are detached everywhere except in L_w, so each loss reaches only its own network.

Other learners (IA2C, COMA, VDN/QMIX value learners) register in :data:`LEARNERS`.
"""
from __future__ import annotations

from typing import Any, Callable

import torch
import torch.nn as nn

from .acting import Actor
from .config import AlgoConfig
from .episodes import Batch
from .mixers import make_mixer
from .networks import build_trunks, dirichlet_concentration, masked_logits, needs_mean
from .targets import compute_targets, masked_mean

LEARNERS: dict[str, Callable[..., "IVDACLearner"]] = {}


def register_learner(name: str):
    def deco(cls):
        LEARNERS[name] = cls
        return cls
    return deco


def make_learner(actor: Actor, env_info: dict[str, Any], cfg: AlgoConfig):
    if cfg.learner not in LEARNERS:
        raise ValueError(f"unknown learner {cfg.learner!r}; known: {sorted(LEARNERS)}")
    return LEARNERS[cfg.learner](actor, env_info, cfg)


@register_learner("ivdac")
class IVDACLearner:
    def __init__(self, actor: Actor, env_info: dict[str, Any], cfg: AlgoConfig):
        self.actor, self.cfg = actor, cfg
        n = int(env_info["n_agents"])
        self.n_value = actor.n_needs if cfg.needs != "none" else 1
        self.critic = nn.ModuleDict({
            "value": build_trunks(actor.in_dim, self.n_value, actor.n_groups, cfg.model),
            "mixer": make_mixer(cfg.mixer, n, int(env_info["state_shape"]), cfg.mixer_cfg),
        })
        params = list(actor.parameters()) + list(self.critic.parameters())
        groups = params
        self.anneal_needs_lr = cfg.needs_lr_anneal_steps > 0 and actor.needs is not None
        if self.anneal_needs_lr:
            # the needs network in its own parameter group so that its lr can be annealed alone
            # (RMSprop / Adam are invariant to the loss scale, so annealing needs_coef would not
            # slow the needs network down; its learning rate does)
            needs_ids = {id(p) for p in actor.needs.parameters()}
            groups = [{"params": [p for p in params if id(p) not in needs_ids]},
                      {"params": [p for p in params if id(p) in needs_ids]}]
        if cfg.optimizer == "rmsprop":
            self.optimizer = torch.optim.RMSprop(groups, lr=cfg.lr, alpha=cfg.optim_alpha, eps=cfg.optim_eps)
        else:
            self.optimizer = torch.optim.Adam(groups, lr=cfg.lr, eps=cfg.optim_eps)
        self.params = params
        # env steps seen by update(): the needs-lr schedule's clock (not checkpointed: a resumed
        # run restarts the schedule)
        self.env_steps = 0
        if cfg.needs_kl_coef > 0 and cfg.needs == "learned":
            p = (torch.full((actor.n_needs,), 1.0 / actor.n_needs) if actor.needs_preset is None
                 else torch.as_tensor(actor.needs_preset, dtype=torch.float32).clamp_min(1e-3))
            self.needs_prior = p / p.sum()
        else:
            self.needs_prior = None

    # ------------------------------------------------------------------ pieces
    def utility_values(self, obs: torch.Tensor) -> torch.Tensor:
        """obs (B, T, n, d) -> V_i^vec (B, T, n, K)."""
        B, T, n, _ = obs.shape
        a = self.actor
        x = a.preprocess(obs, torch.arange(n).expand(B, T, n))
        xr = x.permute(0, 2, 1, 3).reshape(B * n, T, -1)
        v, _ = self.critic["value"].rows(xr, a.agent_group.repeat(B))
        return v.reshape(B, n, T, -1).permute(0, 2, 1, 3)

    def value_weights(self, z: torch.Tensor | None, like: torch.Tensor) -> torch.Tensor:
        """Detached needs weights that turn V_i^vec into V_i (mean weights for a Dirichlet:
        E[w] . V^vec is exact since V_i is linear in w)."""
        if self.cfg.needs == "none":
            return torch.ones_like(like[..., :1])
        if self.cfg.needs == "fixed":
            return self.actor.fixed_needs.expand_as(like)
        return needs_mean(z, self.cfg.needs_dist).detach()

    def team_reward(self, b: Batch) -> torch.Tensor:
        """r_t (B, T)  # Eq. (reward): sum_i w_i,t . u_i,t + beta * extrinsic"""
        c = self.cfg
        if c.needs == "none":
            return b.extrinsic * c.reward_scale
        r_i = (b.needs_w * b.utilities).sum(-1)                          # [B, T, n]
        return (r_i.sum(-1) + c.beta_extrinsic * b.extrinsic) * c.reward_scale

    def targets(self, rewards, values, b: Batch) -> torch.Tensor:
        c = self.cfg
        return compute_targets(c.target, rewards, values, b.terminated, b.mask, c.gamma, c.n_step, c.td_lambda)

    # ------------------------------------------------------------------ losses
    def losses(self, b: Batch) -> dict[str, torch.Tensor]:
        """Every loss term (unweighted) plus diagnostics, as tensors."""
        c = self.cfg
        T = b.actions.shape[1]
        logits, z = self.actor.sequence_outputs(b.obs)                   # [B, T+1, n, A], [B, T+1, n, K]
        v_vec = self.utility_values(b.obs)                               # [B, T+1, n, Kv]
        w_val = self.value_weights(z, v_vec)                             # [B, T+1, n, Kv]
        v_i = (w_val * v_vec).sum(-1)                                    # [B, T+1, n]  Eq. (state_value_net)
        v_tot = self.critic["mixer"](v_i, b.state)                       # [B, T+1]     Eq. (ivdac_mix_loss)

        r = self.team_reward(b)                                          # [B, T]
        y = self.targets(r, v_tot.detach(), b)                           # [B, T]       Eq. (y_t)
        td = y - v_tot[:, :T]
        out: dict[str, torch.Tensor] = {"critic": masked_mean(td ** 2, b.mask)}
        adv = td.detach()                                                # Eq. (adv)

        # actor: -log pi(a_i|o_i) A_t, shared advantage          # Eq. (action_grd)
        lg = masked_logits(logits[:, :T], b.avail[:, :T])
        logp_all = torch.log_softmax(lg, -1)
        logp = logp_all.gather(-1, b.actions.unsqueeze(-1)).squeeze(-1)  # [B, T, n]
        out["policy"] = -masked_mean(logp * adv.unsqueeze(-1), b.mask)
        ent = -(logp_all.exp() * logp_all).sum(-1)                       # [B, T, n]
        out["entropy"] = masked_mean(ent, b.mask)

        if c.needs != "none":
            u = b.utilities * c.reward_scale
            y_vec = self.targets(u, v_vec.detach(), b)                   # [B, T, n, K]
            err = y_vec - v_vec[:, :T]
            out["category"] = masked_mean(err ** 2, b.mask)
            adv_vec = err.detach()
        else:
            out["category"] = v_tot.new_zeros(())
        if c.needs == "learned":
            zt = z[:, :T]
            if c.needs_grad == "advantage":
                w = needs_mean(zt, c.needs_dist)
                out["needs"] = -masked_mean((w * adv_vec).sum(-1), b.mask)   # Eq. (needs_grd)
            else:
                dist = torch.distributions.Dirichlet(dirichlet_concentration(zt))
                lw = dist.log_prob(b.needs_w.clamp_min(1e-6) / b.needs_w.clamp_min(1e-6).sum(-1, keepdim=True))
                out["needs"] = -masked_mean(lw * adv.unsqueeze(-1), b.mask)  # Eq. (needs_grd), sampled w
            if c.needs_dist == "dirichlet":
                out["needs_entropy"] = masked_mean(
                    torch.distributions.Dirichlet(dirichlet_concentration(zt)).entropy(), b.mask)
            else:
                w = needs_mean(zt, "softmax")
                out["needs_entropy"] = masked_mean(-(w * torch.log(w.clamp_min(1e-8))).sum(-1), b.mask)
            if self.needs_prior is not None:
                out["needs_kl"] = needs_kl(needs_mean(zt, c.needs_dist), self.needs_prior, b.mask)
        else:
            out["needs"] = v_tot.new_zeros(())
            out["needs_entropy"] = v_tot.new_zeros(())
        out["v_tot"] = masked_mean(v_tot[:, :T].detach(), b.mask)
        out["target"] = masked_mean(y.detach(), b.mask)
        out["adv_abs"] = masked_mean(adv.abs(), b.mask)
        return out

    def total_loss(self, L: dict[str, torch.Tensor]) -> torch.Tensor:
        c = self.cfg
        return (L["policy"] - c.entropy_coef * L["entropy"] + c.critic_coef * L["critic"]
                + c.category_coef * L["category"] + c.needs_coef * L["needs"]
                - c.needs_entropy_coef * L["needs_entropy"]
                + (c.needs_kl_coef * L["needs_kl"] if "needs_kl" in L else 0.0))

    def needs_lr(self) -> float:
        """Current learning rate of the needs network (needs_lr_anneal_steps: linear to 0)."""
        c = self.cfg
        if not self.anneal_needs_lr:
            return c.lr
        return c.lr * max(0.0, 1.0 - self.env_steps / c.needs_lr_anneal_steps)

    def update(self, b: Batch) -> dict[str, float]:
        """One gradient step on the batch; bumps the actor's policy version."""
        L = self.losses(b)
        loss = self.total_loss(L)
        if self.anneal_needs_lr:
            self.optimizer.param_groups[1]["lr"] = self.needs_lr()
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        gn = torch.nn.utils.clip_grad_norm_(self.params, self.cfg.grad_clip)
        self.optimizer.step()
        self.actor.version += 1
        out = {k: float(v.item()) for k, v in L.items()}
        out["loss"] = float(loss.item())
        out["grad_norm"] = float(gn.item())
        self.env_steps += b.env_steps
        if self.anneal_needs_lr:
            out["needs_lr"] = self.optimizer.param_groups[1]["lr"]
        return out

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        return self.critic.state_dict()

    def load_state_dict(self, sd: dict[str, Any]) -> None:
        self.critic.load_state_dict(sd)


def needs_kl(w: torch.Tensor, prior: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Masked mean of KL(w || prior) = sum_k w_k (log w_k - log p_k); w (..., K), prior (K,)."""
    p = prior.to(w)
    kl = (w * (torch.log(w.clamp_min(1e-8)) - torch.log(p))).sum(-1)
    return masked_mean(kl, mask)

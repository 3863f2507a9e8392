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
    'mirror_meta': L_w = KL(w* || w_i), w* ∝ softmax(phi_k) · exp(Â), the prior phi_k of robot
             kind k learned by the extrinsic meta-gradient (+ KL(softmax(phi_k) || p));
             'mirror_team': the same target around p · exp(rho_k / T), rho_k the running
             correlation of Â_k with an extrinsic team critic's advantage (robot kind k)
    L_cat  = (y_i^vec - V_i^vec)^2   per-category regression of per-category utility returns

VDAC baselines (needs='none'): one value per agent (K = 1), extrinsic team reward.
The needs weights are detached everywhere except in L_w, so each loss reaches only its own network.

The other learners (IA2C, COMA, the VDN / QMIX value learners, MAPPO: ``baselines``) register in
:data:`LEARNERS` too.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from typing import Any

import torch
import torch.nn as nn

from .acting import Actor, sequence_live_rows
from .averaging import PolicyAverage
from .config import AlgoConfig
from .episodes import Batch
from .mixers import make_mixer
from .networks import alive_rows, build_trunks, dirichlet_concentration, masked_logits, needs_mean
from .targets import compute_targets, masked_mean, vtrace_returns

LEARNERS: dict[str, Callable[..., IVDACLearner]] = {}


def register_learner(name: str):
    def deco(cls):
        LEARNERS[name] = cls
        return cls

    return deco


def make_learner(actor: Actor, env_info: dict[str, Any], cfg: AlgoConfig):
    from . import baselines  # noqa: F401  (registers IA2C, COMA, the value learners, MAPPO)

    if cfg.learner not in LEARNERS:
        raise ValueError(f"unknown learner {cfg.learner!r}; known: {sorted(LEARNERS)}")
    return LEARNERS[cfg.learner](actor, env_info, cfg)


def make_optimizer(params, cfg: AlgoConfig) -> torch.optim.Optimizer:
    """The algorithm's optimiser (RMSprop or Adam) over parameters or parameter groups."""
    if cfg.optimizer == "rmsprop":
        return torch.optim.RMSprop(params, lr=cfg.lr, alpha=cfg.optim_alpha, eps=cfg.optim_eps)
    return torch.optim.Adam(params, lr=cfg.lr, eps=cfg.optim_eps)


@register_learner("ivdac")
class IVDACLearner:
    def __init__(self, actor: Actor, env_info: dict[str, Any], cfg: AlgoConfig):
        self.actor, self.cfg = actor, cfg
        n = int(env_info["n_agents"])
        # one value per need category, + V_i^ext (extrinsic_value) after them
        self.n_value = actor.n_needs + int(cfg.extrinsic_value) if cfg.needs != "none" else 1
        S = int(env_info["state_shape"])
        self.critic = nn.ModuleDict(
            {
                "value": build_trunks(actor.in_dim, self.n_value, actor.n_groups, cfg.model),
                "mixer": make_mixer(cfg.mixer, n, S, cfg.mixer_cfg),
            }
        )
        self.meta_needs = cfg.needs == "learned" and cfg.needs_grad in ("meta", "mirror_meta")
        self.team_anchor = cfg.needs == "learned" and cfg.needs_grad == "mirror_team"
        if self.meta_needs or self.team_anchor:
            # an extrinsic team critic (VDAC-style) whose advantage anchors the needs network
            self.critic["ext_value"] = build_trunks(actor.in_dim, 1, actor.n_groups, cfg.model)
            self.critic["ext_mixer"] = make_mixer(cfg.mixer, n, S, cfg.mixer_cfg)
        if cfg.needs == "learned":
            # the character prior p: the needs_init preset, or uniform (= Neutral)
            p = (
                torch.full((actor.n_needs,), 1.0 / actor.n_needs)
                if actor.needs_preset is None
                else torch.as_tensor(actor.needs_preset, dtype=torch.float32).clamp_min(1e-3)
            )
            self.needs_prior = p / p.sum()
        else:
            self.needs_prior = None
        self.need_names = list(env_info.get("need_names") or [])
        self.learned_prior = cfg.needs == "learned" and cfg.needs_grad == "mirror_meta"
        if self.team_anchor:
            self.critic["needs_anchor"] = TeamAnchor(actor.n_kinds, actor.n_needs)
        if self.learned_prior:
            # the mean weights of each robot kind (logits, starting at the character prior)
            self.critic["needs_prior"] = LearnedPrior(actor.n_kinds, self.needs_prior)
        # env steps seen by update(): the clock of the needs-lr schedule and warm-up (restored
        # from the training state's counters on resume)
        self.env_steps = 0
        # losses() called by update() (not by a diagnostic): the team anchor may observe the batch
        self.training_step = False
        params = list(actor.parameters()) + list(self.critic.parameters())
        self.own_needs_lr = actor.needs is not None and (
            cfg.needs_lr_anneal_steps > 0 or cfg.needs_lr_scale != 1.0
        )
        # the needs network and the learned prior in parameter groups of their own so that their
        # lr can be set alone (RMSprop / Adam are invariant to the loss scale, so a smaller
        # needs_coef would not slow the needs network down; its learning rate does)
        own = {}
        if self.own_needs_lr:
            own["needs"] = {id(p) for p in actor.needs.parameters()}
        if self.learned_prior:
            own["prior"] = {id(p) for p in self.critic["needs_prior"].parameters()}
        taken = set().union(*own.values())
        groups = [{"params": [p for p in params if id(p) not in taken]}]
        self.group_index = {}
        lr = {"needs": self.needs_lr(), "prior": cfg.lr * cfg.needs_prior_lr_scale}
        for name, ids in own.items():
            self.group_index[name] = len(groups)
            groups.append({"params": [p for p in params if id(p) in ids], "lr": lr[name]})
        self.optimizer = make_optimizer(groups, cfg)
        # the deployed policy (an average of the actor's weights) when policy_average_rate is set
        self.policy_average = (
            PolicyAverage(cfg.policy_average_rate) if cfg.policy_average_rate > 0 else None
        )
        for g in self.optimizer.param_groups:  # the unannealed lr of each group
            g["base_lr"] = g["lr"]
        self.params = params

    # ------------------------------------------------------------------ pieces
    def utility_values(
        self, obs: torch.Tensor, head: str = "value", live: torch.Tensor | None = None
    ) -> torch.Tensor:
        """obs (B, T, n, d) -> V_i^vec (B, T, n, K) (``head`` 'ext_value': extrinsic, K = 1);
        a feed-forward critic (or a truncated-BPTT GRU, in windows) computes only the ``live``
        rows (B, T, n) (others 0)."""
        B, T, n, _ = obs.shape
        a = self.actor
        if live is not None and not a.recurrent:
            return a.packed_rows(self.critic[head], obs, live)
        xr, group = a.sequence_rows(obs)
        v, _ = self.critic[head].rows(xr, group, live=sequence_live_rows(live))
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
        r_i = (b.needs_w * b.utilities).sum(-1)  # [B, T, n]
        return (r_i.sum(-1) + c.beta_extrinsic * b.extrinsic) * c.reward_scale

    def extrinsic_shares(self, b: Batch, live: torch.Tensor) -> torch.Tensor:
        """(B, T, n): each live robot's equal share of beta * the extrinsic reward (scaled as
        r_t), the reward V_i^ext values; the shares of a step sum to its extrinsic term of r_t."""
        c = self.cfg
        n_live = live.sum(-1, keepdim=True).clamp_min(1.0)
        return (c.beta_extrinsic * c.reward_scale) * b.extrinsic.unsqueeze(-1) * live / n_live

    def targets(
        self, rewards, values, b: Batch, log_rho: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Critic targets y_t (Eq. y_t); for episodes acted by older policies (``log_rho`` the
        joint log-ratio pi / mu per step) the V-trace targets, which equal TD(lambda) on-policy."""
        c = self.cfg
        if log_rho is not None:
            return vtrace_returns(
                rewards,
                values,
                b.terminated,
                b.mask,
                c.gamma,
                c.td_lambda,
                log_rho,
                c.vtrace_rho_bar,
                c.vtrace_c_bar,
            )[0]
        return compute_targets(
            c.target, rewards, values, b.terminated, b.mask, c.gamma, c.n_step, c.td_lambda
        )

    def policy_lag_ratio(
        self, logp: torch.Tensor, b: Batch, live: torch.Tensor
    ) -> tuple[torch.Tensor | None, torch.Tensor | None]:
        """(log_rho (B, T), clipped rho (B, T)) of the joint action of the live robots, pi over
        the behaviour policy mu that acted, when the batch says what mu was; else (None, None)."""
        mu = getattr(b, "behaviour_logp", None)
        if mu is None or self.cfg.off_policy != "vtrace":
            return None, None
        log_rho = ((logp.detach() - mu) * live).sum(-1)
        return log_rho, torch.exp(log_rho).clamp(max=self.cfg.vtrace_rho_bar)

    # ------------------------------------------------------------------ losses
    def losses(self, b: Batch) -> dict[str, torch.Tensor]:
        """Every loss term (unweighted) plus diagnostics, as tensors."""
        c = self.cfg
        T = b.actions.shape[1]
        # a dead robot's values are 0 (its utilities are 0 from its death on): it adds nothing
        # to V_tot or to a bootstrap, so its outputs reach no loss (only the no-op is left to it)
        alive_b = alive_rows(b.avail)  # [B, T+1, n]
        alive = alive_b.to(b.obs.dtype)
        logits, z = self.actor.sequence_outputs(b.obs, alive_b)  # [B, T+1, n, A], [B, T+1, n, K]
        v_all = self.utility_values(b.obs, live=alive_b) * alive.unsqueeze(-1)  # [B, T+1, n, Kv]
        v_vec = v_all[..., : self.n_value - int(c.extrinsic_value)]  # [B, T+1, n, K]
        w_val = self.value_weights(z, v_vec)  # [B, T+1, n, K]
        v_i = (w_val * v_vec).sum(-1)  # [B, T+1, n]  Eq. (state_value_net)
        if c.extrinsic_value:
            v_i = v_i + v_all[..., -1]  # + V_i^ext: V_i values all of r_t
        v_tot = self.critic["mixer"](v_i, b.state)  # [B, T+1]     Eq. (ivdac_mix_loss)

        # every per-agent term counts live robots on real steps only: a dead robot has only the
        # no-op, zero utilities and nothing to learn (a third of melee agent-steps)
        live = alive[:, :T] * b.mask.unsqueeze(-1)  # [B, T, n] (= live_agent_steps)
        lg = masked_logits(logits[:, :T], b.avail[:, :T])
        logp_all = torch.log_softmax(lg, -1)
        logp = logp_all.gather(-1, b.actions.unsqueeze(-1)).squeeze(-1)  # [B, T, n]
        log_rho, rho = self.policy_lag_ratio(logp, b, live)

        r = self.team_reward(b)  # [B, T]
        y = self.targets(r, v_tot.detach(), b, log_rho)  # [B, T]       Eq. (y_t)
        td = y - v_tot[:, :T]
        out: dict[str, torch.Tensor] = {"critic": masked_mean(td**2, b.mask)}
        adv = td.detach() if rho is None else rho * td.detach()  # Eq. (adv), V-trace weighted

        # actor: -log pi(a_i|o_i) A_t, shared advantage          # Eq. (action_grd)
        out["policy"] = -masked_mean(logp * adv.unsqueeze(-1), live)
        ent = -(logp_all.exp() * logp_all).sum(-1)  # [B, T, n]
        out["entropy"] = masked_mean(ent, live)

        if c.needs != "none":
            u = b.utilities * c.reward_scale
            if c.extrinsic_value:
                u = torch.cat([u, self.extrinsic_shares(b, live).unsqueeze(-1)], -1)
            y_vec = self.targets(u, v_all.detach(), b, log_rho)  # [B, T, n, Kv]
            err = y_vec - v_all[:, :T]
            out["category"] = masked_mean(err**2, live)
            adv_vec = err[..., : v_vec.shape[-1]].detach()  # the need categories'
        else:
            out["category"] = v_tot.new_zeros(())
        meta = None
        if self.meta_needs or self.team_anchor:
            v_ext = self.critic["ext_mixer"](
                self.utility_values(b.obs, "ext_value", alive_b)[..., 0] * alive, b.state
            )  # [B, T+1]
            td_ext = self.targets(b.extrinsic, v_ext.detach(), b) - v_ext[:, :T]
            out["ext_critic"] = masked_mean(td_ext**2, b.mask)
            if self.meta_needs:
                meta = self.meta_needs_loss(
                    b, logp, td_ext.detach(), self.meta_weights(z[:, :T]), v_tot.detach(), live
                )
            elif self.training_step:
                self.critic["needs_anchor"].observe(
                    adv_vec, td_ext.detach(), live, self.actor.agent_kind, c.needs_anchor_rate
                )
        if c.needs == "learned":
            out.update(self.needs_losses(z[:, :T], adv_vec, adv, b, live, meta))
        else:
            out["needs"] = v_tot.new_zeros(())
            out["needs_entropy"] = v_tot.new_zeros(())
        out["v_tot"] = masked_mean(v_tot[:, :T].detach(), b.mask)
        out["target"] = masked_mean(y.detach(), b.mask)
        out["adv_abs"] = masked_mean(adv.abs(), b.mask)
        return out

    def needs_losses(
        self,
        zt: torch.Tensor,
        adv_vec: torch.Tensor,
        adv: torch.Tensor,
        b: Batch,
        live: torch.Tensor,
        meta: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        """The needs network's loss (Eq. needs_grd or a stable form, ``needs_grad``; 'meta' is
        given as ``meta``), the needs entropy and KL(w || p) to the character prior;
        zt [B, T, n, K] needs-head outputs."""
        c = self.cfg
        w = needs_mean(zt, c.needs_dist)
        if c.needs_grad == "advantage":
            needs = -masked_mean((w * adv_vec).sum(-1), live)  # Eq. (needs_grd)
        elif c.needs_grad in ("mirror", "mirror_meta", "mirror_team"):
            if self.learned_prior:
                prior = self.critic["needs_prior"].weights()[self.actor.agent_kind].detach()
            elif self.team_anchor:
                prior = self.critic["needs_anchor"].prior(
                    self.needs_prior, c.needs_anchor_temperature
                )
                prior = prior[self.actor.agent_kind]  # [n, K]
            else:
                prior = self.needs_prior
            target = mirror_target(adv_vec, live, prior, c.needs_temperature)
            needs = masked_mean(kl_divergence(target, w), live)
        elif c.needs_grad == "meta":
            needs = meta
        else:
            dist = torch.distributions.Dirichlet(dirichlet_concentration(zt))
            lw = dist.log_prob(
                b.needs_w.clamp_min(1e-6) / b.needs_w.clamp_min(1e-6).sum(-1, keepdim=True)
            )
            needs = -masked_mean(lw * adv.unsqueeze(-1), live)  # Eq. (needs_grd), sampled w
        if c.needs_dist == "dirichlet":
            ent = torch.distributions.Dirichlet(dirichlet_concentration(zt)).entropy()
        else:
            ent = -(w * torch.log(w.clamp_min(1e-8))).sum(-1)
        out = {"needs": needs, "needs_entropy": masked_mean(ent, live)}
        names = self.need_names or [str(k) for k in range(w.shape[-1])]
        if self.learned_prior:
            # the prior moves by the meta-gradient; its KL to the character keeps it interior
            out["needs_prior"] = meta
            prior_w = self.critic["needs_prior"].weights()  # [kinds, K]
            if c.needs_kl_coef > 0:
                out["needs_kl"] = kl_divergence(prior_w, self.needs_prior).mean()
            for name, v in zip(names, prior_w.detach().mean(0)):
                out[f"needs_prior_{name}"] = v  # mean over robot kinds
        elif c.needs_kl_coef > 0:
            out["needs_kl"] = needs_kl(w, self.needs_prior, live)
        if self.team_anchor:
            for name, v in zip(names, self.critic["needs_anchor"].rho.mean(0)):
                out[f"needs_anchor_{name}"] = v  # rho, mean over robot kinds
        return out

    def meta_weights(self, zt: torch.Tensor) -> torch.Tensor:
        """The needs weights the meta-gradient differentiates: the needs network's (needs_grad
        'meta'), or, for 'mirror_meta', their values with the gradient routed to the learned
        prior: softmax(phi_k + log w - phi_k (detached)) = w, d/dphi_k the softmax Jacobian."""
        w = needs_mean(zt, self.cfg.needs_dist)
        if not self.learned_prior:
            return w
        phi = self.critic["needs_prior"].logits[self.actor.agent_kind]  # [n, K]
        return torch.softmax(phi + (torch.log(w.detach().clamp_min(1e-8)) - phi.detach()), -1)

    def meta_needs_loss(
        self,
        b: Batch,
        logp: torch.Tensor,
        adv_ext: torch.Tensor,
        w: torch.Tensor,
        v_tot: torch.Tensor,
        live: torch.Tensor,
    ) -> torch.Tensor:
        """Extrinsic-anchored needs objective (a first-order LIIR / LIRPG meta-gradient).

        The policy step theta' = theta - alpha grad L_pi(theta; w) depends on the needs weights
        w through the innate advantage A_t(w). To first order the extrinsic policy loss after it
        is L_ex(theta') = L_ex(theta) + alpha/N sum_{t,i} c_{t,i} A_t(w), where
        c_{t,i} = grad_theta log pi(a_{t,i}) . grad_theta L_ex (a directional derivative, taken by
        central differences). So the needs loss is mean_{t,i} c_{t,i} y_t(w): the innate return
        y_t(w) (targets from r_t = sum_i w_i . u_i, V_tot detached) rises where the step it
        causes helps the extrinsic team critic, and the needs network cannot inflate it.
        w [B, T, n, K]: the weights to differentiate (:meth:`meta_weights`)."""
        c = self.cfg
        L_ex = -masked_mean(logp * adv_ext.unsqueeze(-1), live)
        params = list(self.actor.policy.parameters())
        h = torch.autograd.grad(L_ex, params, retain_graph=True)
        coef = directional_logp(self.actor, b, h) * live  # [B, T, n]
        coef = coef / coef.pow(2).sum().div(live.sum().clamp_min(1.0)).sqrt().clamp_min(1e-12)
        r = ((w * b.utilities).sum(-1).sum(-1) + c.beta_extrinsic * b.extrinsic) * c.reward_scale
        y = self.targets(r, v_tot, b)  # [B, T], a function of w
        return masked_mean(coef * y.unsqueeze(-1), live)

    def total_loss(self, L: dict[str, torch.Tensor]) -> torch.Tensor:
        c = self.cfg
        needs_on = float(self.env_steps >= c.needs_warmup_steps)  # critic warm-up
        return (
            L["policy"]
            - self.entropy_coef() * L["entropy"]
            + c.critic_coef * L["critic"]
            + c.critic_coef * L.get("ext_critic", 0.0)
            + c.category_coef * L["category"]
            + needs_on
            * (
                c.needs_coef * (L["needs"] + L.get("needs_prior", 0.0))
                - c.needs_entropy_coef * L["needs_entropy"]
                + (c.needs_kl_coef * L["needs_kl"] if "needs_kl" in L else 0.0)
            )
        )

    def entropy_coef(self) -> float:
        """The policy entropy bonus now: entropy_coef, annealed linearly to
        entropy_anneal_final x entropy_coef over entropy_anneal_steps env steps when that is set."""
        c = self.cfg
        T = c.entropy_anneal_steps
        if T <= 0:
            return c.entropy_coef
        left = max(0.0, 1.0 - self.env_steps / T)  # 1 at the start, 0 from T on
        return c.entropy_coef * (c.entropy_anneal_final + (1.0 - c.entropy_anneal_final) * left)

    def needs_lr(self) -> float:
        """Current learning rate of the needs network: lr * needs_lr_scale, annealed linearly
        to 0 over needs_lr_anneal_steps when that is set."""
        c = self.cfg
        lr = c.lr * (c.needs_lr_scale if self.own_needs_lr else 1.0)
        if c.needs_lr_anneal_steps > 0:
            lr *= max(0.0, 1.0 - self.env_steps / c.needs_lr_anneal_steps)
        return lr

    def lr_factor(self) -> float:
        """The factor of every learning rate: 1 - env_steps / lr_anneal_steps (at least 0) when
        lr_anneal_steps is set, else 1."""
        T = self.cfg.lr_anneal_steps
        return max(0.0, 1.0 - self.env_steps / T) if T > 0 else 1.0

    def update(self, b: Batch) -> dict[str, float]:
        """One gradient step on the batch; bumps the actor's policy version."""
        self.training_step = True
        try:
            L = self.losses(b)
        finally:
            self.training_step = False
        loss = self.total_loss(L)
        if self.own_needs_lr:
            self.optimizer.param_groups[self.group_index["needs"]]["base_lr"] = self.needs_lr()
        factor = self.lr_factor()
        for g in self.optimizer.param_groups:  # (a checkpoint of before the anneal has no base_lr)
            g["lr"] = g.setdefault("base_lr", g["lr"]) * factor
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        gn = torch.nn.utils.clip_grad_norm_(self.params, self.cfg.grad_clip)
        self.optimizer.step()
        self.actor.version += 1
        if self.policy_average is not None:
            self.policy_average.update(self.actor)
        out = {k: float(v.item()) for k, v in L.items()}
        out["loss"] = float(loss.item())
        out["grad_norm"] = float(gn.item())
        self.env_steps += b.env_steps
        if self.own_needs_lr:
            out["needs_lr"] = self.optimizer.param_groups[self.group_index["needs"]]["lr"]
        if self.cfg.lr_anneal_steps > 0:
            out["lr"] = self.optimizer.param_groups[0]["lr"]
        return out

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        return self.critic.state_dict()

    def load_state_dict(self, sd: dict[str, Any]) -> None:
        self.critic.load_state_dict(sd)


class LearnedPrior(nn.Module):
    """Learned mean needs weights per robot kind: softmax of logits that start at the prior p."""

    def __init__(self, n_kinds: int, prior: torch.Tensor):
        super().__init__()
        self.logits = nn.Parameter(torch.log(prior).repeat(n_kinds, 1))  # [kinds, K]

    def weights(self) -> torch.Tensor:
        return torch.softmax(self.logits, -1)


class TeamAnchor(nn.Module):
    """'mirror_team': rho [kinds, K], the running correlation of each category's standardised
    advantage with the extrinsic team critic's advantage, over live agent-steps of each robot
    kind; the prior of the mirror target is p · exp(rho / T), normalised (bounded by e^(2 / T)
    between categories, so the optimum stays interior)."""

    def __init__(self, n_kinds: int, n_needs: int):
        super().__init__()
        self.register_buffer("rho", torch.zeros(n_kinds, n_needs))

    @torch.no_grad()
    def observe(
        self,
        adv_vec: torch.Tensor,
        adv_ext: torch.Tensor,
        live: torch.Tensor,
        kind: torch.Tensor,
        rate: float,
    ) -> None:
        """adv_vec [B, T, n, K], adv_ext [B, T] (the team's, shared by its robots), live [B, T, n],
        kind [n] robot kind of each agent: rho <- (1 - rate) rho + rate corr (kinds seen only)."""
        for k in range(self.rho.shape[0]):
            m = live[..., kind == k].unsqueeze(-1)  # [B, T, n_k, 1]
            count = m.sum()
            if count < 2:
                continue
            a = adv_vec[..., kind == k, :]
            e = adv_ext.unsqueeze(-1).unsqueeze(-1).expand_as(a)
            da = (a - (a * m).sum((0, 1, 2)) / count) * m
            de = (e - (e * m).sum((0, 1, 2)) / count) * m
            corr = (da * de).sum((0, 1, 2)) / (
                (da.pow(2).sum((0, 1, 2)) * de.pow(2).sum((0, 1, 2))).sqrt() + 1e-8
            )
            self.rho[k] = (1 - rate) * self.rho[k] + rate * corr

    def prior(self, p: torch.Tensor, temperature: float) -> torch.Tensor:
        """The mirror target's prior per kind [kinds, K]."""
        return torch.softmax(torch.log(p.to(self.rho)) + self.rho / temperature, -1)


def kl_divergence(p: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """KL(p || q) = sum_k p_k (log p_k - log q_k) over the last dim (q broadcasts, e.g. (K,))."""
    q = q.to(p)
    return (p * (torch.log(p.clamp_min(1e-8)) - torch.log(q.clamp_min(1e-8)))).sum(-1)


@torch.no_grad()
def directional_logp(
    actor: Actor, b: Batch, direction: Sequence[torch.Tensor], step: float = 1e-2
) -> torch.Tensor:
    """d/de log pi_{theta + e d}(a_{t,i}) at e = 0 for every agent-step [B, T, n], by central
    differences with a parameter change of L2 norm ``step`` (policy networks only)."""
    T = b.actions.shape[1]
    norm = torch.sqrt(sum((d.double() ** 2).sum() for d in direction)).item()
    if norm == 0.0:
        return b.actions.new_zeros(b.actions.shape, dtype=torch.float32)
    eps = step / norm
    logps = []
    for sign in (1.0, -1.0):
        policy = copy.deepcopy(actor.policy)
        for p, d in zip(policy.parameters(), direction):
            p.add_(d, alpha=sign * eps)
        lg = masked_logits(actor.sequence_logits(b.obs, policy)[:, :T], b.avail[:, :T])
        logps.append(torch.log_softmax(lg, -1).gather(-1, b.actions.unsqueeze(-1)).squeeze(-1))
    return (logps[0] - logps[1]) / (2.0 * eps)


def needs_kl(w: torch.Tensor, prior: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Masked mean of KL(w || prior); w (..., K), prior (K,)."""
    return masked_mean(kl_divergence(w, prior), mask)


def mirror_target(
    adv_vec: torch.Tensor, live: torch.Tensor, prior: torch.Tensor, temperature: float
) -> torch.Tensor:
    """Mirror-descent needs target w* ∝ p · exp(Â / λ) (the maximiser of w . Â - λ KL(w || p)).

    adv_vec [B, T, n, K] per-category advantages (detached), standardised per category over live
    agent-steps (``live`` [B, T, n]) so that no category wins by its scale alone and the batch
    mean tilt is zero: on average w* is the prior, the needs network cannot drift to a corner."""
    m = live.unsqueeze(-1)
    count = m.sum().clamp_min(1.0)
    mean = (adv_vec * m).sum((0, 1, 2)) / count
    std = ((((adv_vec - mean) ** 2) * m).sum((0, 1, 2)) / count).sqrt()
    a_hat = (adv_vec - mean) / (std + 1e-6)
    return torch.softmax(torch.log(prior.to(adv_vec)) + a_hat / temperature, -1)

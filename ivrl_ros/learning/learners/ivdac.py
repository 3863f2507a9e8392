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
             or, 'mirror' (the default), KL(w* || w_i), w* ∝ p · exp(Â_i / λ) (:func:`mirror_target`)
    L_cat  = (y_i^vec - V_i^vec)^2   per-category regression of per-category utility returns

With ``reward_norm`` each category of u_i and the extrinsic reward are first divided by the
running RMS of their own discounted return (:class:`~.reward_norm.ReturnScale`), so that r_t and
the category targets do not depend on the units the env gives them.

VDAC (``learner: vdac``, no needs): one value per agent (K = 1), the extrinsic team reward.
The needs weights are detached everywhere except in L_w, so each loss reaches only its own network.

The learner of the ``ivdac`` and ``vdac`` families (:data:`ivrl_ros.learning.learners.LEARNERS`).
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn as nn

from ..acting import Actor, sequence_live_rows
from ..algo_config import IVDACConfig, VDACConfig
from ..episodes import Batch
from ..mixers import make_mixer
from ..networks import alive_rows, build_trunks, masked_logits
from ..targets import compute_targets, masked_mean, vtrace_returns
from .common import make_optimizer
from .reward_norm import ReturnScale


class IVDACLearner:
    """The IVDAC / VDAC update: the critic, the category values, the policy and the needs
    network, one gradient step per batch."""

    def __init__(self, actor: Actor, env_info: dict[str, Any], cfg: VDACConfig | IVDACConfig):
        self.actor, self.cfg = actor, cfg
        n = int(env_info["n_agents"])
        self.n_value = actor.n_needs if cfg.needs != "none" else 1  # one value per need category
        S = int(env_info["state_shape"])
        self.critic = nn.ModuleDict(
            {
                "value": build_trunks(actor.in_dim, self.n_value, actor.n_groups, cfg.model),
                "mixer": make_mixer(cfg.mixer, n, S, cfg.mixer_cfg),
            }
        )
        if getattr(cfg, "reward_norm", False):
            # the per-category and extrinsic return scales: buffers of the critic, so they go
            # into checkpoints with it
            beta = cfg.reward_norm_beta
            self.critic["utility_scale"] = ReturnScale(actor.n_needs, cfg.gamma, beta)
            self.critic["extrinsic_scale"] = ReturnScale(1, cfg.gamma, beta)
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
        # env steps seen by update(): the clock of the needs warm-up and the entropy anneal
        # (restored from the training state's counters on resume)
        self.env_steps = 0
        params = list(actor.parameters()) + list(self.critic.parameters())
        groups: list[dict[str, Any]] = [{"params": params}]
        if actor.needs is not None and cfg.needs_lr_scale != 1.0:
            # the needs network in a parameter group of its own with its own lr (RMSprop / Adam
            # are invariant to the loss scale, so a smaller needs_coef would not slow it down)
            own = {id(p) for p in actor.needs.parameters()}
            groups = [
                {"params": [p for p in params if id(p) not in own]},
                {"params": [p for p in params if id(p) in own], "lr": cfg.lr * cfg.needs_lr_scale},
            ]
        self.optimizer = make_optimizer(groups, cfg)
        self.params = params

    # ------------------------------------------------------------------ pieces
    def utility_values(self, obs: torch.Tensor, live: torch.Tensor | None = None) -> torch.Tensor:
        """obs (B, T, n, d) -> V_i^vec (B, T, n, K); a feed-forward critic (or a truncated-BPTT
        GRU, in windows) computes only the ``live`` rows (B, T, n) (others 0)."""
        B, T, n, _ = obs.shape
        a = self.actor
        if live is not None and not a.recurrent:
            return a.packed_rows(self.critic["value"], obs, live)
        xr, group = a.sequence_rows(obs)
        v, _ = self.critic["value"].rows(xr, group, live=sequence_live_rows(live))
        return v.reshape(B, n, T, -1).permute(0, 2, 1, 3)

    def value_weights(self, z: torch.Tensor | None, like: torch.Tensor) -> torch.Tensor:
        """Detached needs weights that turn V_i^vec into V_i."""
        if self.cfg.needs == "none":
            return torch.ones_like(like[..., :1])
        if self.cfg.needs == "fixed":
            return self.actor.fixed_needs.expand_as(like)
        return torch.softmax(z, -1).detach()

    def team_reward(self, b: Batch) -> torch.Tensor:
        """r_t (B, T)  # Eq. (reward): sum_i w_i,t . u_i,t + beta * extrinsic"""
        c = self.cfg
        if c.needs == "none":
            return b.extrinsic * c.reward_scale
        u, ext = self.reward_units(b)
        r_i = (b.needs_w * u).sum(-1)  # [B, T, n]
        return (r_i.sum(-1) + c.beta_extrinsic * ext) * c.reward_scale

    def reward_units(self, b: Batch) -> tuple[torch.Tensor, torch.Tensor]:
        """(utilities [B, T, n, K], extrinsic [B, T]) as the innate reward weighs them: the env's
        units, or with ``reward_norm`` each divided by its running return scale."""
        if "utility_scale" not in self.critic:
            return b.utilities, b.extrinsic
        ext = self.critic["extrinsic_scale"](b.extrinsic.unsqueeze(-1)).squeeze(-1)
        return self.critic["utility_scale"](b.utilities), ext

    @torch.no_grad()
    def update_reward_scales(self, b: Batch) -> None:
        """Fold a training batch into the return scales (``reward_norm``; else nothing)."""
        if "utility_scale" not in self.critic:
            return
        T = b.actions.shape[1]
        live = alive_rows(b.avail)[:, :T].to(b.utilities.dtype) * b.mask.unsqueeze(-1)
        self.critic["utility_scale"].update(b.utilities, b.mask, live)
        self.critic["extrinsic_scale"].update(b.extrinsic.unsqueeze(-1), b.mask, b.mask)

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
        v_vec = self.utility_values(b.obs, live=alive_b) * alive.unsqueeze(-1)  # [B, T+1, n, K]
        w_val = self.value_weights(z, v_vec)  # [B, T+1, n, K]
        v_i = (w_val * v_vec).sum(-1)  # [B, T+1, n]  Eq. (state_value_net)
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
            u = self.reward_units(b)[0] * c.reward_scale
            y_vec = self.targets(u, v_vec.detach(), b, log_rho)  # [B, T, n, K]
            err = y_vec - v_vec[:, :T]
            out["category"] = masked_mean(err**2, live)
            adv_vec = err.detach()
        else:
            out["category"] = v_tot.new_zeros(())
        if c.needs == "learned":
            out.update(self.needs_losses(z[:, :T], adv_vec, live))
        else:
            out["needs"] = v_tot.new_zeros(())
            out["needs_entropy"] = v_tot.new_zeros(())
        out["v_tot"] = masked_mean(v_tot[:, :T].detach(), b.mask)
        out["target"] = masked_mean(y.detach(), b.mask)
        out["adv_abs"] = masked_mean(adv.abs(), b.mask)
        return out

    def needs_losses(
        self, zt: torch.Tensor, adv_vec: torch.Tensor, live: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        """The needs network's loss (``needs_grad``: Eq. needs_grd, or the mirror target) and the
        needs entropy (a diagnostic); zt [B, T, n, K] needs-head outputs."""
        c = self.cfg
        w = torch.softmax(zt, -1)
        if c.needs_grad == "advantage":
            needs = -masked_mean((w * adv_vec).sum(-1), live)  # Eq. (needs_grd)
        else:
            target = mirror_target(adv_vec, live, self.needs_prior, c.needs_temperature)
            needs = masked_mean(kl_divergence(target, w), live)
        ent = -(w * torch.log(w.clamp_min(1e-8))).sum(-1)
        return {"needs": needs, "needs_entropy": masked_mean(ent, live)}

    def total_loss(self, L: dict[str, torch.Tensor]) -> torch.Tensor:
        """The weighted sum of the loss terms; the needs loss is off during the critic warm-up."""
        c = self.cfg
        loss = L["policy"] - self.entropy_coef() * L["entropy"] + c.critic_coef * L["critic"]
        if c.needs == "none":  # VDAC: no category values, no needs network
            return loss
        needs_on = float(self.env_steps >= c.needs_warmup_steps)
        return loss + c.category_coef * L["category"] + needs_on * (c.needs_coef * L["needs"])

    def entropy_coef(self) -> float:
        """The policy entropy bonus now: entropy_coef, annealed linearly to 0 over
        entropy_anneal_steps env steps when that is set."""
        c = self.cfg
        T = c.entropy_anneal_steps
        if T <= 0:
            return c.entropy_coef
        return c.entropy_coef * max(0.0, 1.0 - self.env_steps / T)  # 1 at the start, 0 from T on

    def update(self, b: Batch) -> dict[str, float]:
        """One gradient step on the batch; bumps the actor's policy version."""
        self.update_reward_scales(b)
        L = self.losses(b)
        loss = self.total_loss(L)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        gn = torch.nn.utils.clip_grad_norm_(self.params, self.cfg.grad_clip)
        self.optimizer.step()
        self.actor.version += 1
        out = {k: float(v.item()) for k, v in L.items()}
        out["loss"] = float(loss.item())
        out["grad_norm"] = float(gn.item())
        self.env_steps += b.env_steps
        return out

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        return self.critic.state_dict()

    def load_state_dict(self, sd: dict[str, Any]) -> None:
        self.critic.load_state_dict(sd)


def kl_divergence(p: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """KL(p || q) = sum_k p_k (log p_k - log q_k) over the last dim (q broadcasts, e.g. (K,))."""
    q = q.to(p)
    return (p * (torch.log(p.clamp_min(1e-8)) - torch.log(q.clamp_min(1e-8)))).sum(-1)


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

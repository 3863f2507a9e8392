"""Typed algorithm configs: one dataclass per learner family, and the algorithm files' loader.

An algorithm lives in ``config/algorithms/<name>.yaml``: flat keys, of which ``learner`` picks the
family (:data:`ALGO_FAMILIES`) and every other key must be a field of that family, so a file (or
an ``--set algo.<field>=...``) can set only what its learner has; a key of another learner is a
ConfigError that names the learner. A family's defaults are its named algorithm
(``IVDACConfig()`` is ``ivdac_mix``, ``ValueConfig()`` is ``qmix``, ...), so a file states what it
changes. Every family shares :class:`AlgoConfig`'s fields (discount, targets, optimiser, model).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal

from sim.config import ConfigError, apply_overrides, from_dict, load_yaml
from sim.paths import CONFIG_DIR

ALGO_DIR = CONFIG_DIR / "algorithms"


@dataclass
class ModelConfig:
    """Per-agent networks (policy, needs, utility value)."""

    arch: Literal["gru", "mlp"] = "gru"
    """policy / value trunk: GRU agent (VDAC/PyMARL style) or feed-forward MLP"""
    hidden: int = 64
    """hidden width of the policy and value trunks (GRU hidden 64 as in VDAC)"""
    needs_hidden: int = 64
    """hidden width of the needs network (always an MLP on the current observation)"""
    param_sharing: Literal["kind", "all"] = "kind"
    """share parameters across agents of one robot kind ('kind') or across all agents ('all')"""
    agent_id_onehot: bool = True
    """append the agent-id one-hot to the observation (inside Actor)"""
    kind_onehot: bool = True
    """append the robot-kind one-hot to the observation (inside Actor)"""
    bptt_window: int = 0
    """GRU trunks: backpropagate at most this many steps (truncated BPTT; the forward values stay
    those of the whole episode); 0: through whole episodes"""
    frames: int = 1
    """MLP trunks: the networks see the last ``frames`` observations, newest first (frame
    stacking: the feed-forward arch's memory; zeros before an episode's first step)"""

    def __post_init__(self):
        if self.bptt_window < 0:
            raise ConfigError(f"model.bptt_window: must be >= 0, got {self.bptt_window}")
        if self.frames < 1:
            raise ConfigError(f"model.frames: must be >= 1, got {self.frames}")
        if self.frames > 1 and self.arch != "mlp":
            raise ConfigError(
                "model.frames stacks observations for arch 'mlp'; the GRU has its own memory"
            )


@dataclass
class MixerConfig:
    """QMIX-style monotonic mixer (Eq. ivdac_mix_loss)."""

    embed: int = 32
    """mixing-network hidden width"""
    hypernet_embed: int = 64
    """hidden width of the 2-layer weight hypernetworks"""


@dataclass
class AlgoConfig:
    """What every learner has; the base of the families below (not an algorithm by itself)."""

    needs: ClassVar[str] = "none"
    """the families without a needs network learn from the extrinsic team reward"""
    action_selection: ClassVar[str] = "sample"
    """how the agents explore: sample the policy's softmax ('epsilon_greedy': the value family)"""

    name: str = ""
    """algorithm name (run names, plots); each family's default is its named algorithm"""
    learner: str = ""
    """the learner family (:data:`ALGO_FAMILIES`; ivrl_ros.learning.learners.LEARNERS)"""
    reward_scale: float = 1.0
    """multiply the team reward (and utilities) by this before learning"""
    gamma: float = 0.99
    """discount"""
    target: Literal["nstep", "td_lambda"] = "td_lambda"
    """critic target y_t (Eq. y_t): n-step return or TD(lambda) return"""
    n_step: int = 5
    """n of the n-step return"""
    td_lambda: float = 0.8
    """lambda of the TD(lambda) return"""
    optimizer: Literal["rmsprop", "adam"] = "rmsprop"
    """optimiser"""
    lr: float = 5e-4
    """learning rate"""
    optim_alpha: float = 0.99
    """RMSprop smoothing constant"""
    optim_eps: float = 1e-5
    """optimiser epsilon"""
    grad_clip: float = 10.0
    """global gradient-norm clip"""
    model: ModelConfig = field(default_factory=ModelConfig)
    """the per-agent networks"""

    def __post_init__(self):
        family = FAMILY_OF.get(type(self))
        if family is None:
            raise ConfigError("AlgoConfig is the base of the learner families; use one of them")
        if self.learner != family:
            raise ConfigError(
                f"algo.learner: {type(self).__name__} is the {family!r} learner, "
                f"got {self.learner!r}"
            )
        if not 0.0 <= self.gamma <= 1.0:
            raise ConfigError(f"algo.gamma: must be in [0, 1], got {self.gamma}")
        if not 0.0 <= self.td_lambda <= 1.0:
            raise ConfigError(f"algo.td_lambda: must be in [0, 1], got {self.td_lambda}")
        if self.n_step < 1:
            raise ConfigError(f"algo.n_step: must be >= 1, got {self.n_step}")
        if self.lr <= 0 or self.grad_clip <= 0 or self.reward_scale <= 0:
            raise ConfigError("algo.lr, algo.grad_clip and algo.reward_scale must be > 0")

    @property
    def corrects_policy_lag(self) -> bool:
        """The learner corrects episodes acted by older policies (V-trace, the VDAC family)."""
        return False

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str = "algo") -> AlgoConfig:
        """A nested ``algo`` block of a config (sim.config's loader calls this): its learner's
        family, :func:`algo_from_dict`."""
        return algo_from_dict(data, where)


@dataclass
class ActorCriticConfig(AlgoConfig):
    """The loss weights of the actor-critic families."""

    entropy_coef: float = 0.01
    """policy entropy bonus"""
    critic_coef: float = 0.5
    """weight of the critic loss"""


@dataclass
class VDACConfig(ActorCriticConfig):
    """VDAC (``learner: vdac``; the defaults are vdac_mix): the IVDAC update without a needs
    network, learning from the extrinsic team reward (learners/ivdac.py)."""

    name: str = "vdac_mix"
    learner: str = "vdac"
    mixer: Literal["sum", "qmix"] = "qmix"
    """the mixer of the local values into V_tot (ivrl_ros.learning.mixers.MIXERS)"""
    mixer_cfg: MixerConfig = field(default_factory=MixerConfig)
    """the qmix mixer's widths"""
    entropy_anneal_steps: int = 0
    """anneal the policy entropy bonus linearly from entropy_coef to 0 over this many env steps,
    then hold it at 0, so the policy that trains late is the near-deterministic one a greedy
    evaluation runs; 0: off"""
    off_policy: Literal["vtrace", "none"] = "vtrace"
    """episodes acted by an older policy (a batch with behaviour log-probabilities): V-trace
    targets and ratio-weighted advantages (Espeholt et al. 2018; on-policy data: exactly the
    TD(lambda) targets), or 'none' (treated as on-policy)"""
    vtrace_rho_bar: float = 1.0
    """V-trace: truncation of the importance ratio in the targets and the policy gradient"""
    vtrace_c_bar: float = 1.0
    """V-trace: truncation of the trace coefficients c_t = lambda min(c_bar, ratio)"""

    def __post_init__(self):
        super().__post_init__()
        if self.entropy_anneal_steps < 0:
            raise ConfigError("algo.entropy_anneal_steps: must be >= 0")
        if self.vtrace_rho_bar <= 0 or self.vtrace_c_bar <= 0:
            raise ConfigError("algo.vtrace_rho_bar and algo.vtrace_c_bar must be > 0")

    @property
    def corrects_policy_lag(self) -> bool:
        return self.off_policy == "vtrace"


@dataclass
class IVDACConfig(VDACConfig):
    """IVDAC (``learner: ivdac``; the defaults are ivdac_mix): VDAC with innate values, the team
    reward r_t = sum_i w_i . u_i + beta_extrinsic * extrinsic, from learned or fixed needs
    weights w_i."""

    name: str = "ivdac_mix"
    learner: str = "ivdac"
    reward_scale: float = 0.2
    needs: Literal["learned", "fixed"] = "learned"
    """needs weights: a learned needs network, or a fixed character preset (``character``)"""
    needs_grad: Literal["advantage", "mirror"] = "mirror"
    """needs loss: 'advantage', -(w . A_vec) with per-category advantages (the paper's form), or
    'mirror': KL(w* || w) to the mirror-descent target w* ∝ p · exp(Â / needs_temperature),
    Â the per-category advantages standardised over live agent-steps, p the needs_init prior"""
    needs_temperature: float = 1.0
    """needs_grad 'mirror': temperature λ of the target tilt exp(Â / λ) (larger: closer to p)"""
    needs_lr_scale: float = 0.1
    """the needs network's learning rate is lr * needs_lr_scale (its own optimiser group if != 1)"""
    needs_warmup_steps: int = 10_000
    """needs loss off until the learner has trained on this many env steps (critic warm-up)"""
    needs_init: str | list[float] = "uniform"
    """initial needs weights (bias of the needs head): 'uniform', a character preset name, or the
    weights themselves (one per need)"""
    character: str | list[float] = "Neutral"
    """needs='fixed': a character preset name (config/needs.yaml via sim.needs, the project's
    scenarios) or the weights themselves (one per need, any env)"""
    beta_extrinsic: float = 5.0
    """team reward r_t = sum_i w_i . u_i + beta * extrinsic reward"""
    category_coef: float = 0.5
    """weight of the per-category utility value regression"""
    needs_coef: float = 1.0
    """weight of the needs loss (Eq. needs_grd)"""
    reward_norm: bool = False
    """divide each need category's utilities, and the extrinsic reward, by the running RMS of
    its own discounted return (learners/reward_norm.py) before the needs weights, beta_extrinsic
    and reward_scale weigh them: the innate reward's scale then does not depend on the units
    the env gives each category (studies/reward_units/)"""
    reward_norm_beta: float = 0.99
    """reward_norm: decay per update of the running mean squares (debiased)"""
    entropy_anneal_steps: int = 250_000

    def __post_init__(self):
        super().__post_init__()
        if self.needs_warmup_steps < 0:
            raise ConfigError("algo.needs_warmup_steps: must be >= 0")
        if self.needs_temperature <= 0 or self.needs_lr_scale <= 0:
            raise ConfigError("algo.needs_temperature and algo.needs_lr_scale must be > 0")
        if not 0.0 < self.reward_norm_beta < 1.0:
            raise ConfigError(
                f"algo.reward_norm_beta: must be in (0, 1), got {self.reward_norm_beta}"
            )


@dataclass
class IA2CConfig(ActorCriticConfig):
    """IA2C (``learner: ia2c``): independent actor-critics (learners/ia2c.py)."""

    name: str = "ia2c"
    learner: str = "ia2c"


@dataclass
class COMAConfig(ActorCriticConfig):
    """COMA (``learner: coma``): a centralised critic Q(s, a) (learners/coma.py)."""

    name: str = "coma"
    learner: str = "coma"
    critic_hidden: int = 128
    """width of the centralised critic Q(s, a) (a 3-layer MLP)"""
    target_update_episodes: int = 200
    """copy the critic to the target critic every this many collected episodes"""

    def __post_init__(self):
        super().__post_init__()
        if min(self.critic_hidden, self.target_update_episodes) < 1:
            raise ConfigError("algo.critic_hidden and algo.target_update_episodes must be >= 1")


@dataclass
class MAPPOConfig(ActorCriticConfig):
    """MAPPO (``learner: mappo``): clipped PPO with a centralised value V(s) (learners/mappo.py)."""

    name: str = "mappo"
    learner: str = "mappo"
    td_lambda: float = 0.95
    optimizer: Literal["rmsprop", "adam"] = "adam"
    ppo_epochs: int = 5
    """optimisation passes over each batch"""
    ppo_clip: float = 0.2
    """clip range of the probability ratio (and of the value change)"""
    value_norm: bool = True
    """normalise the value targets with running statistics (Yu et al. 2022)"""

    def __post_init__(self):
        super().__post_init__()
        if self.ppo_epochs < 1:
            raise ConfigError(f"algo.ppo_epochs: must be >= 1, got {self.ppo_epochs}")
        if not 0.0 < self.ppo_clip < 1.0:
            raise ConfigError(f"algo.ppo_clip: must be in (0, 1), got {self.ppo_clip}")


@dataclass
class ValueConfig(AlgoConfig):
    """VDN / QMIX (``learner: q``; the defaults are qmix): epsilon-greedy agents on Q_i, an episode
    replay buffer and target networks (learners/value.py)."""

    action_selection: ClassVar[str] = "epsilon_greedy"

    name: str = "qmix"
    learner: str = "q"
    target: Literal["nstep", "td_lambda"] = "nstep"
    n_step: int = 1
    mixer: Literal["sum", "qmix"] = "qmix"
    """Q_tot's mixer: 'sum' (VDN) or 'qmix' (QMIX)"""
    mixer_cfg: MixerConfig = field(default_factory=MixerConfig)
    """the qmix mixer's widths"""
    epsilon_start: float = 1.0
    """exploration rate at the start of training"""
    epsilon_finish: float = 0.05
    """exploration rate after the anneal"""
    epsilon_anneal_steps: int = 50_000
    """env steps of the linear anneal from epsilon_start to epsilon_finish"""
    replay_episodes: int = 5000
    """episodes the replay buffer holds (oldest dropped first)"""
    replay_batch: int = 32
    """episodes sampled from the replay buffer per update"""
    target_update_episodes: int = 200
    """copy the online networks to the target networks every this many collected episodes"""
    double_q: bool = True
    """double-Q bootstrap (online argmax, target value)"""

    def __post_init__(self):
        super().__post_init__()
        if not 0.0 <= self.epsilon_finish <= self.epsilon_start <= 1.0:
            raise ConfigError(
                "algo.epsilon_*: need 0 <= epsilon_finish <= epsilon_start <= 1, got "
                f"{self.epsilon_finish}, {self.epsilon_start}"
            )
        if self.epsilon_anneal_steps < 0:
            raise ConfigError("algo.epsilon_anneal_steps: must be >= 0")
        if min(self.replay_batch, self.target_update_episodes) < 1:
            raise ConfigError("algo.replay_batch and algo.target_update_episodes must be >= 1")
        if self.replay_batch > self.replay_episodes:
            raise ConfigError(
                f"algo.replay_batch ({self.replay_batch}) exceeds algo.replay_episodes "
                f"({self.replay_episodes})"
            )


ALGO_FAMILIES: dict[str, type[AlgoConfig]] = {
    "ivdac": IVDACConfig,
    "vdac": VDACConfig,
    "ia2c": IA2CConfig,
    "coma": COMAConfig,
    "mappo": MAPPOConfig,
    "q": ValueConfig,
}
"""learner key -> its config family (the learners registry, learners.LEARNERS, has the same keys)"""
FAMILY_OF = {cls: key for key, cls in ALGO_FAMILIES.items()}


def algo_family(learner: str) -> type[AlgoConfig]:
    """The config class of ``learner``; ConfigError naming the known ones."""
    if learner not in ALGO_FAMILIES:
        raise ConfigError(
            f"algo.learner: unknown learner {learner!r}; known: {sorted(ALGO_FAMILIES)}"
        )
    return ALGO_FAMILIES[learner]


def algo_from_dict(data: Mapping[str, Any], where: str = "algo") -> AlgoConfig:
    """An algorithm's flat dict (an algorithm file, a checkpoint's ``algo``) as its learner's
    config; a key that learner does not have is a ConfigError naming the learner."""
    learner = data.get("learner", "ivdac")
    if not isinstance(learner, str):
        raise ConfigError(f"{where}.learner: expected a string, got {learner!r}")
    family = algo_family(learner)
    try:
        return from_dict(family, data, where)
    except ConfigError as e:
        raise ConfigError(f"learner {learner!r}: {e}") from None


def load_algo(name_or_path: str, _seen: tuple[str, ...] = ()) -> dict[str, Any]:
    """Raw dict of an algorithm file: a name in config/algorithms/ or a path.

    A ``base: <algorithm>`` key (a file beside this one, a built-in name or a path) starts from
    that algorithm file and overrides its fields: a variant states only what it changes, and is
    named after its own file unless it sets ``name``. Bases may chain; a cycle is an error.
    """
    p = Path(name_or_path)
    if not p.suffix:
        p = ALGO_DIR / f"{name_or_path}.yaml"
    if not p.exists():
        known = sorted(q.stem for q in ALGO_DIR.glob("*.yaml"))
        raise ConfigError(f"unknown algorithm {name_or_path!r}; known: {known}")
    data = load_yaml(p)
    base = data.pop("base", None)
    if base is None:
        return data
    if not isinstance(base, str):
        raise ConfigError(f"{p}: 'base' must be an algorithm name, got {base!r}")
    if str(p.resolve()) in _seen:
        raise ConfigError(f"{p}: the chain of 'base' algorithms is a cycle")
    # a bare name: a file beside this one, else a built-in algorithm; else a path
    near = p.parent / f"{base}.yaml"
    target = base if Path(base).suffix else (str(near) if near.exists() else base)
    try:
        merged = load_algo(target, _seen + (str(p.resolve()),))
    except ConfigError as e:
        raise ConfigError(f"{p.name}: base {base!r}: {e}") from None
    merged["name"] = p.stem  # a variant is never named after its base (run names, plots)
    return merge_algo(merged, data)


def merge_algo(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with the fields of ``over`` (a variant file, train.yaml's ``algo:`` block); the
    nested blocks (``model``, ``mixer_cfg``) are merged key by key. ``base`` is changed in place
    and returned."""
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(base.get(k), Mapping):
            base[k] = {**base[k], **v}
        else:
            base[k] = v
    return base


def apply_algo_overrides(data: dict[str, Any], overrides: list[str]) -> AlgoConfig:
    """An algorithm dict with ``field=value`` overrides (``model.hidden=32`` for nested fields),
    as its learner's config: what ``--set algo.<field>=value`` does for the fast trainer; a typo
    is a ConfigError. ``data`` is changed in place (its nested blocks are copied first)."""
    for k, v in data.items():
        if isinstance(v, Mapping):
            data[k] = dict(v)
    return algo_from_dict(apply_overrides(data, list(overrides)))


def algo_with_overrides(name_or_path: str, overrides: list[str]) -> AlgoConfig:
    """An algorithm file (a name in config/algorithms/ or a path) with ``field=value`` overrides."""
    return apply_algo_overrides(load_algo(name_or_path), overrides)


def describe(path: Path) -> str:
    """A config file's one-line description: the first line of its opening comment, a clause it
    leaves open for the next line dropped."""
    first = path.read_text(encoding="utf-8").partition("\n")[0]
    if not first.startswith("#"):
        return ""
    text = first.lstrip("#").strip()
    if text.count("(") > text.count(")"):  # "... (splash damage on contact;"
        text = text[: text.rindex("(")]
    return text.rstrip(" ,;:")


def algorithm_list() -> list[tuple[str, str]]:
    """(name, one-line description) of every algorithm in config/algorithms/, sorted."""
    return [(p.stem, describe(p)) for p in sorted(ALGO_DIR.glob("*.yaml"))]

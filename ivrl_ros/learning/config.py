"""Typed configuration of the learning core (algorithm, model, training run).

Loaded from YAML with ``sim.config.from_dict`` (unknown keys are errors). An algorithm lives in
``config/algorithms/<name>.yaml`` (an :class:`AlgoConfig`); a training run in ``config/train.yaml``
(a :class:`TrainConfig` that names its algorithm and may override single algorithm fields).
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from sim.config import ConfigError, apply_overrides, from_dict, load_yaml
from sim.paths import CONFIG_DIR

REPO_ROOT = Path(__file__).resolve().parents[2]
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
    """One algorithm of the IVDAC family (and the VDAC / fixed-character baselines)."""

    name: str = "ivdac_mix"
    """human-readable algorithm name (used in run names and plots)"""
    learner: str = "ivdac"
    """learner registry key (ivrl_ros.learning.learners.LEARNERS)"""
    mixer: str = "qmix"
    """mixer registry key (ivrl_ros.learning.mixers.MIXERS): 'sum' or 'qmix'"""
    needs: Literal["learned", "fixed", "none"] = "learned"
    """needs weights: learned needs network, a fixed character preset, or none (extrinsic reward)"""
    needs_grad: Literal["advantage", "mirror"] = "advantage"
    """needs loss: 'advantage', -(w . A_vec) with per-category advantages (the paper's / reference
    IVRL form), or 'mirror': KL(w* || w) to the mirror-descent target w* ∝ p · exp(Â /
    needs_temperature), Â the per-category advantages standardised over live agent-steps, p the
    needs_init prior (bounded, with an interior optimum)"""
    needs_temperature: float = 1.0
    """needs_grad 'mirror': temperature λ of the target tilt exp(Â / λ) (larger: closer to p)"""
    needs_lr_scale: float = 1.0
    """the needs network's learning rate is lr * needs_lr_scale (its own optimiser group if != 1)"""
    needs_warmup_steps: int = 0
    """needs loss off until the learner has trained on this many env steps (critic warm-up)"""
    needs_init: str | list[float] = "uniform"
    """initial needs weights (bias of the needs head): 'uniform', a character preset name, or the
    weights themselves (one per need)"""
    character: str | list[float] = "Neutral"
    """needs='fixed': a character preset name (config/needs.yaml via sim.needs, the project's
    scenarios) or the weights themselves (one per need, any env)"""
    beta_extrinsic: float = 0.0
    """team reward r_t = sum_i w_i . u_i + beta * extrinsic reward"""
    reward_scale: float = 1.0
    """multiply the team reward (and utilities) by this before learning"""
    gamma: float = 0.99
    """discount"""
    target: Literal["nstep", "td_lambda"] = "td_lambda"
    """critic target y_t (Eq. y_t): n-step return or TD(lambda) return, bootstrapped from V_tot"""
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
    critic_coef: float = 0.5
    """weight of the V_tot critic loss (Eq. ivdac_mix_loss / ivdac_sum_loss)"""
    category_coef: float = 0.5
    """weight of the per-category utility value regression"""
    entropy_coef: float = 0.01
    """policy entropy bonus"""
    needs_coef: float = 1.0
    """weight of the needs loss (Eq. needs_grd)"""
    entropy_anneal_steps: int = 0
    """anneal the policy entropy bonus linearly from entropy_coef to entropy_anneal_final x
    entropy_coef (default 0) over this many env steps, then hold it there, so the policy that
    trains late is the near-deterministic one a greedy evaluation runs; 0: off"""
    off_policy: Literal["vtrace", "none"] = "vtrace"
    """episodes acted by an older policy (a batch with behaviour log-probabilities): V-trace
    targets and ratio-weighted advantages (Espeholt et al. 2018; on-policy data: exactly the
    TD(lambda) targets), or 'none' (treated as on-policy)"""
    vtrace_rho_bar: float = 1.0
    """V-trace: truncation of the importance ratio in the targets and the policy gradient"""
    vtrace_c_bar: float = 1.0
    """V-trace: truncation of the trace coefficients c_t = lambda min(c_bar, ratio)"""
    action_selection: Literal["sample", "epsilon_greedy"] = "sample"
    """how agents explore: sample the policy's softmax, or (value learners) epsilon-greedy over
    the Q-values that the same network then outputs"""
    epsilon_start: float = 1.0
    """epsilon_greedy: exploration rate at the start of training"""
    epsilon_finish: float = 0.05
    """epsilon_greedy: exploration rate after the anneal"""
    epsilon_anneal_steps: int = 50_000
    """epsilon_greedy: env steps of the linear anneal from epsilon_start to epsilon_finish"""
    replay_episodes: int = 5000
    """value learners: episodes the replay buffer holds (oldest dropped first)"""
    replay_batch: int = 32
    """value learners: episodes sampled from the replay buffer per update"""
    target_update_episodes: int = 200
    """value learners and COMA: copy the online networks to the target networks every this many
    collected episodes"""
    double_q: bool = True
    """value learners: double-Q bootstrap (online argmax, target value)"""
    critic_hidden: int = 128
    """COMA: width of the centralised critic Q(s, a) (a 3-layer MLP)"""
    ppo_epochs: int = 5
    """MAPPO: optimisation passes over each batch"""
    ppo_clip: float = 0.2
    """MAPPO: clip range of the probability ratio (and of the value change)"""
    value_norm: bool = True
    """MAPPO: normalise the value targets with running statistics (Yu et al. 2022)"""
    model: ModelConfig = field(default_factory=ModelConfig)
    mixer_cfg: MixerConfig = field(default_factory=MixerConfig)

    def __post_init__(self):
        if not 0.0 <= self.gamma <= 1.0:
            raise ConfigError(f"algo.gamma: must be in [0, 1], got {self.gamma}")
        if not 0.0 <= self.td_lambda <= 1.0:
            raise ConfigError(f"algo.td_lambda: must be in [0, 1], got {self.td_lambda}")
        if self.n_step < 1:
            raise ConfigError(f"algo.n_step: must be >= 1, got {self.n_step}")
        if self.lr <= 0 or self.grad_clip <= 0 or self.reward_scale <= 0:
            raise ConfigError("algo.lr, algo.grad_clip and algo.reward_scale must be > 0")
        if min(self.needs_warmup_steps, self.entropy_anneal_steps) < 0:
            raise ConfigError("algo.needs_warmup_steps and algo.entropy_anneal_steps must be >= 0")
        if self.learner != "ivdac" and self.entropy_anneal_steps > 0:
            raise ConfigError(
                f"algo.entropy_anneal_steps: only the 'ivdac' learner has it, not {self.learner!r}"
            )
        if self.needs_temperature <= 0 or self.needs_lr_scale <= 0:
            raise ConfigError("algo.needs_temperature and algo.needs_lr_scale must be > 0")
        if not 0.0 <= self.epsilon_finish <= self.epsilon_start <= 1.0:
            raise ConfigError(
                "algo.epsilon_*: need 0 <= epsilon_finish <= epsilon_start <= 1, got "
                f"{self.epsilon_finish}, {self.epsilon_start}"
            )
        if (
            min(
                self.epsilon_anneal_steps,
                self.replay_episodes - 1,
                self.replay_batch - 1,
                self.target_update_episodes - 1,
                self.ppo_epochs - 1,
                self.critic_hidden - 1,
            )
            < 0
        ):
            raise ConfigError(
                "algo.epsilon_anneal_steps must be >= 0 and algo.replay_episodes, "
                "replay_batch, target_update_episodes, ppo_epochs, critic_hidden >= 1"
            )
        if self.replay_batch > self.replay_episodes:
            raise ConfigError(
                f"algo.replay_batch ({self.replay_batch}) exceeds algo.replay_episodes "
                f"({self.replay_episodes})"
            )
        if self.vtrace_rho_bar <= 0 or self.vtrace_c_bar <= 0:
            raise ConfigError("algo.vtrace_rho_bar and algo.vtrace_c_bar must be > 0")
        if not 0.0 < self.ppo_clip < 1.0:
            raise ConfigError(f"algo.ppo_clip: must be in (0, 1), got {self.ppo_clip}")
        if self.learner != "ivdac" and self.needs != "none":
            raise ConfigError(
                f"algo.learner {self.learner!r} learns from the extrinsic team reward: "
                f"it takes needs: none, got needs: {self.needs!r}"
            )
        value_learner = self.learner == "q"
        if value_learner != (self.action_selection == "epsilon_greedy"):
            raise ConfigError(
                "algo.action_selection: epsilon_greedy goes with the value learner "
                f"(learner: q) and only with it; got learner {self.learner!r} with "
                f"{self.action_selection!r}"
            )


@dataclass
class TrainConfig:
    """One training run on the fast (in-process, vectorised) path."""

    algorithm: str = "ivdac_mix"
    """algorithm file config/algorithms/<algorithm>.yaml"""
    algo: AlgoConfig = field(default_factory=AlgoConfig)
    """the algorithm (filled from the algorithm file; train.yaml 'algo:' keys override it)"""
    scenario: str = "homogeneous_long_range"
    """sim scenario, or your own SMAC-style env as 'package.module:function' (see learning.envs;
    ``--env`` on the command line)"""
    seed: int = 0
    """seed of torch, numpy and the arenas"""
    env_overrides: dict[str, Any] = field(default_factory=dict)
    """keyword overrides passed to sim.make_env"""
    batch_episodes: int = 8
    """episodes collected per batch (one parallel arena per episode)"""
    minibatch_episodes: int = 0
    """episodes per gradient step: 0 = the whole batch (one update per batch); k > 0 splits each
    batch into batch_episodes / k updates of k episodes (in collection order), so many arenas
    collect at once while the updates per env step stay those of batches of k"""
    minibatch_vtrace: bool = False
    """minibatch_episodes: record the collecting policy's log-probabilities so that V-trace
    corrects the later updates of a batch, whose episodes an older version acted (IVDAC / VDAC
    learners with off_policy vtrace); False: every split is learned from as if on-policy"""
    vec_mode: Literal["inproc", "subproc", "batched"] = "inproc"
    """arenas stepped one by one in this process, in worker processes, or as one sim.VecEnv
    (batched rules; the same episodes as inproc, faster)"""
    n_workers: int = 2
    """worker processes for vec_mode='subproc'"""
    total_env_steps: int = 500_000
    """stop after this many environment (team) steps"""
    eval_every: int = 25_000
    """greedy evaluation every this many env steps"""
    eval_episodes: int = 32
    """episodes per greedy evaluation"""
    eval_envs: int | None = None
    """arenas of the greedy evaluations. None: arenas of their own, min(eval_episodes,
    batch_episodes) of them (32 with Ray), so that how often a run is evaluated does not change
    its training; k > 0: k arenas of their own; 0: reuse the training arenas (fewer env copies,
    for a heavy env of your own; an evaluation then changes the training after it, since a
    pymunk arena carries contact state from one episode to the next; the runs made from 45e83cf
    to efd5de5, 2026-12-15 to 2026-12-17)"""
    checkpoint_every: int = 50_000
    """atomic checkpoint every this many env steps (and at the end)"""
    log_every: int = 5_000
    """training-metric CSV row every this many env steps"""
    runs_dir: str = "runs"
    """parent folder of run folders"""
    run_name: str | None = None
    """run folder name (default: <algo>_<scenario>_s<seed>)"""
    torch_threads: int = 1
    """torch intra-op threads (1 on the shared 2-core machine)"""
    tensorboard: bool = True
    """also write TensorBoard events (if the tensorboard package is installed)"""
    progress: bool = True
    """print a progress line"""
    stop_win_rate: float | None = None
    """stop early once a greedy evaluation reaches this win rate (None: run the full budget)"""
    ray_address: str | None = None
    """collect episodes with rollout workers on this Ray cluster ('auto' or host:port; None: in
    this process); see learning.ray_rollouts"""
    ray_workers: int = 2
    """rollout workers on Ray (each holds batch_episodes arenas, or its share of them with
    ray_sync, and asks for one CPU)"""
    ray_sync: bool = False
    """Ray rollouts: split each batch across the workers, all acting with the newest weights, and
    update on the joined batch (on-policy, the single-process algorithm; workers wait for the
    update), instead of workers that never wait and act a version or two behind (V-trace)"""
    max_policy_lag: int = 4
    """Ray rollouts: batches acted by policies more than this many versions old are dropped
    (younger ones are corrected by V-trace)"""
    max_wall_minutes: float | None = None
    """stop (evaluated and checkpointed) once the run has trained this long, wall clock
    (a resumed run counts its earlier time; None: no limit)"""

    def __post_init__(self):
        positive = (
            "total_env_steps",
            "eval_every",
            "eval_episodes",
            "checkpoint_every",
            "log_every",
            "batch_episodes",
            "n_workers",
            "torch_threads",
        )
        for name in positive:
            if getattr(self, name) < 1:
                raise ConfigError(f"{name}: must be >= 1, got {getattr(self, name)}")
        if self.max_wall_minutes is not None and self.max_wall_minutes <= 0:
            raise ConfigError(f"max_wall_minutes: must be > 0 or null, got {self.max_wall_minutes}")
        if self.stop_win_rate is not None and not 0.0 <= self.stop_win_rate <= 1.0:
            raise ConfigError(f"stop_win_rate: must be in [0, 1] or null, got {self.stop_win_rate}")
        if not self.runs_dir or (self.run_name is not None and not self.run_name.strip("./")):
            raise ConfigError("runs_dir and run_name: must name a folder")
        if self.ray_workers < 1 or self.max_policy_lag < 0:
            raise ConfigError("ray_workers must be >= 1 and max_policy_lag >= 0")
        if self.ray_sync and self.ray_workers > self.batch_episodes:
            raise ConfigError(
                f"ray_sync splits each batch across the workers: ray_workers "
                f"({self.ray_workers}) must be <= batch_episodes ({self.batch_episodes})"
            )
        if self.ray_address and self.algo.learner != "ivdac":
            raise ConfigError(
                f"Ray rollouts act with policies a few versions old; learner "
                f"{self.algo.learner!r} does not correct for that (V-trace is in "
                "the IVDAC / VDAC learner): train it in one process"
            )
        if self.eval_envs is not None and self.eval_envs < 0:
            raise ConfigError(f"eval_envs: must be None or >= 0, got {self.eval_envs}")
        k, n = self.minibatch_episodes, self.batch_episodes
        if k < 0 or (k and n % k):
            raise ConfigError(
                f"minibatch_episodes: must be 0 or divide batch_episodes ({n}), got {k}"
            )


def algo_from_dict(data: dict[str, Any]) -> AlgoConfig:
    return from_dict(AlgoConfig, data, "algo")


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


NESTED_ALGO_BLOCKS = ("model", "mixer_cfg")
"""AlgoConfig fields that are blocks of their own: merged key by key, not replaced"""


def merge_algo(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``base`` with the fields of ``over`` (a variant file, train.yaml's ``algo:`` block);
    the nested blocks are merged key by key. ``base`` is changed in place and returned."""
    for k, v in over.items():
        if k in NESTED_ALGO_BLOCKS and isinstance(v, dict) and isinstance(base.get(k), dict):
            base[k] = {**base[k], **v}
        else:
            base[k] = v
    return base


def apply_algo_overrides(data: dict[str, Any], overrides: list[str]) -> AlgoConfig:
    """An algorithm dict with ``field=value`` overrides (``model.hidden=32`` for nested fields),
    as an AlgoConfig: what ``--set algo.<field>=value`` does for the fast trainer; a typo is a
    ConfigError. ``data`` is changed in place."""
    for k in NESTED_ALGO_BLOCKS:
        data[k] = dict(data.get(k) or {})
    return algo_from_dict(apply_overrides(data, list(overrides)))


def algo_with_overrides(name_or_path: str, overrides: list[str]) -> AlgoConfig:
    """An algorithm file (a name in config/algorithms/ or a path) with ``field=value`` overrides."""
    return apply_algo_overrides(load_algo(name_or_path), overrides)


def build_train_config(
    path: str | Path | None = None,
    algorithm: str | None = None,
    scenario: str | None = None,
    seed: int | None = None,
    overrides: list[str] | None = None,
) -> TrainConfig:
    """train.yaml + its algorithm file + CLI flags + ``--set key=value`` overrides -> TrainConfig.

    Precedence (low -> high): dataclass defaults, algorithm file, train.yaml ``algo:`` block,
    CLI flags, ``--set`` overrides.
    """
    data: dict[str, Any] = load_yaml(path) if path is not None else {}
    data = copy.deepcopy(data)
    if algorithm is not None:
        data["algorithm"] = algorithm
    if scenario is not None:
        data["scenario"] = scenario
    if seed is not None:
        data["seed"] = seed
    overrides = list(overrides or [])
    # an --set algorithm=... must pick the file before the algo block is merged
    for o in overrides:
        if o.startswith("algorithm="):
            apply_overrides(data, [o])
    algo_name = data.get("algorithm", TrainConfig.algorithm)
    data["algo"] = merge_algo(load_algo(algo_name), data.get("algo") or {})
    apply_overrides(data, [o for o in overrides if not o.startswith("algorithm=")])
    return from_dict(TrainConfig, data)


def to_dict(cfg: Any) -> dict[str, Any]:
    return dataclasses.asdict(cfg)

"""The SMAC-style env contract shared by every scenario (docs/interfaces.md).

A scenario subclass sets ``name`` (its YAML file) and implements the dynamics hooks:
``_precompute`` (optional), ``_spawn``, ``_advance``, ``_compute_avail``, ``_compute_obs``,
``_compute_state``, ``_counters``. The base class owns config loading, seeding, validation (bad
actions raise before any state changes), per-step caching of obs / state / avail, the info dict,
the read-only ``snapshot()`` and the spawn steps every scenario shares (``_formation``,
``_place_bodies``). Shared geometry (occupancy grids, steering) lives in ``geometry.py``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from sim import robots
from sim.actions import ACTION_NOOP, N_BASIC_ACTIONS, action_name
from sim.arena import Arena
from sim.config import ConfigError
from sim.errors import ActionError
from sim.needs import Needs, load_needs
from sim.open_loop import open_loop_obs
from sim.scenarios.schema import ScenarioConfig, Squad, load_scenario_config
from sim.snapshot import Snapshot, frozen


class UnitTable:
    """Per-unit constant stats as arrays (index = body index: agents first, then opponents)."""

    def __init__(self, cfg: ScenarioConfig, squads: Sequence[Squad]) -> None:
        types = [cfg.unit_types[sq.type] for sq in squads for _ in range(sq.count)]
        self.type_names = [sq.type for sq in squads for _ in range(sq.count)]
        self.n = len(types)
        self.kind = np.array([t.kind_id for t in types], dtype=np.int64)
        self.weapon = np.array([t.weapon_id for t in types], dtype=np.int64)
        self.health = np.array([t.health for t in types], dtype=np.float64)
        self.speed = np.array([t.speed for t in types], dtype=np.float64)
        self.sight = np.array([t.sight for t in types], dtype=np.float64)
        self.reach = np.array([t.weapon_range for t in types], dtype=np.float64)
        self.damage = np.array([t.damage for t in types], dtype=np.float64)
        self.splash = np.array([t.splash_radius for t in types], dtype=np.float64)
        self.radius = np.array([t.radius for t in types], dtype=np.float64)
        self.drain = np.array([t.battery_drain for t in types], dtype=np.float64)

    @staticmethod
    def concat(a: UnitTable, b: UnitTable) -> UnitTable:
        out = UnitTable.__new__(UnitTable)
        out.type_names = a.type_names + b.type_names
        out.n = a.n + b.n
        for k in (
            "kind",
            "weapon",
            "health",
            "speed",
            "sight",
            "reach",
            "damage",
            "splash",
            "radius",
            "drain",
        ):
            setattr(out, k, np.concatenate([getattr(a, k), getattr(b, k)]))
        return out


class ArenaEnv:
    """Base SMAC-style multi-robot env. Subclasses: one per scenario."""

    name: str = ""
    procedural_keys: frozenset[str] = frozenset()
    """the ``procedural`` fields this scenario draws from (none: a fixed scenario)"""

    def __init__(self, seed: int = 0, **overrides: Any) -> None:
        self.config: ScenarioConfig = load_scenario_config(self.name, overrides)
        self._check_procedural()
        self.needs: Needs = load_needs(self.name)
        cfg = self.config
        team = UnitTable(cfg, cfg.team)
        opp = UnitTable(cfg, cfg.opponents) if cfg.opponents else UnitTable(cfg, [])
        self.units = UnitTable.concat(team, opp)
        self.n_agents = team.n
        self.n_opponents = opp.n
        self.n_bodies = self.units.n
        self.episode_limit = cfg.episode_limit
        self.n_needs = self.needs.n_needs
        self._inv_units = 1.0 / self.needs.units.astype(np.float64)
        self.dt = cfg.step_seconds
        self.agent_kinds = [robots.KIND_NAMES[k] for k in team.kind]
        self.agent_names = [f"{k}_{i}" for i, k in enumerate(self.agent_kinds)]
        self.arena = Arena(
            cfg.world.width,
            cfg.world.height,
            cfg.world.obstacles,
            self.units.kind,
            self.units.radius,
            cfg.physics_substeps,
        )
        self._kind_onehot = np.eye(len(robots.KIND_NAMES), dtype=np.float32)[self.units.kind]
        self._seed = seed
        self.rng = np.random.default_rng(seed)
        self.n_actions = N_BASIC_ACTIONS + self._n_engage_slots()
        A = self.n_agents
        self._arange_a = np.arange(A)
        self._step_len = self.units.speed * self.dt  # m per step (n_bodies,)
        self._inv_size = np.array([1.0 / self.arena.width, 1.0 / self.arena.height])
        self._others = np.array(
            [[j for j in range(A) if j != i] for i in range(A)], dtype=np.int64
        ).reshape(A, max(A - 1, 0))  # (A, A - 1) teammates
        self._precompute()
        self.reset()

    # ------------------------------------------------------------------ hooks
    def _n_engage_slots(self) -> int:
        raise NotImplementedError

    def _precompute(self) -> None:
        """Per-env constants, once before the first ``_spawn`` (the config is loaded by then)."""

    def _spawn(self) -> None:
        """Set every per-episode array and body position (called by reset)."""
        raise NotImplementedError

    def _advance(self, actions: np.ndarray) -> tuple[float, bool, bool, np.ndarray]:
        """Apply valid actions; return (reward, terminal_outcome, won, raw_utilities (A, K))."""
        raise NotImplementedError

    def _compute_avail(self) -> np.ndarray:
        raise NotImplementedError

    def _compute_obs(self) -> np.ndarray:
        raise NotImplementedError

    def _compute_state(self) -> np.ndarray:
        raise NotImplementedError

    def _counters(self) -> tuple[int, int, int]:
        """(enemies_killed, n_enemies, allies_dead) for the info dict (mission: targets rescued,
        n_targets, robots dead)."""
        raise NotImplementedError

    def _target_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Mission targets for ``snapshot``: positions (T, 2), known (T,), rescued (T,)."""
        return np.zeros((0, 2)), np.zeros(0, dtype=bool), np.zeros(0, dtype=bool)

    # ------------------------------------------------------------------ API
    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        self.begin_episode(seed)
        return self.get_obs(), self.get_state()

    def begin_episode(self, seed: int | None = None) -> None:
        """``reset`` without computing the first views (they are built when first asked for;
        a VecEnv builds its own)."""
        if seed is not None:
            self._seed = seed
            self.rng = np.random.default_rng(seed)
        self.episode = getattr(self, "episode", -1) + 1  # episodes started since make_env
        self.t = 0
        self.done = False  # the episode is over (terminal outcome or time limit)
        self.won = False
        self._utilities = np.zeros((self.n_agents, self.n_needs), dtype=np.float32)
        self._spawn()
        self._invalidate()

    def step(self, actions: Sequence[int] | np.ndarray) -> tuple[float, bool, dict[str, Any]]:
        if self.done:
            raise ActionError("episode is over: call reset() before step()")
        a = self._validate(actions)
        reward, outcome, won, raw_u = self._advance(a)
        self.t += 1
        timeout = (not outcome) and self.t >= self.episode_limit
        self.done = bool(outcome or timeout)
        self.won = bool(won)
        self._utilities = np.multiply(raw_u, self._inv_units, dtype=np.float32)
        self._invalidate()
        killed, n_enemies, dead = self._counters()
        info = {
            "battle_won": self.won,
            "utilities": self._utilities,
            "extrinsic_reward": float(reward),
            "enemies_killed": killed,
            "n_enemies": n_enemies,
            "allies_dead": dead,
            "episode_limit": bool(timeout),
        }
        return float(reward), self.done, info

    def get_obs(self) -> np.ndarray:
        if self._obs is None:
            if self.config.open_loop:
                self._obs = open_loop_obs(self.n_agents, self.t / self.episode_limit)
            else:
                self._obs = self._compute_obs()
        return self._obs

    def get_obs_agent(self, i: int) -> np.ndarray:
        return self.get_obs()[self._agent_index(i)]

    def get_state(self) -> np.ndarray:
        if self._state is None:
            self._state = self._compute_state()
        return self._state

    def get_avail_actions(self) -> np.ndarray:
        if self._avail is None:
            self._avail = self._compute_avail()
        return self._avail

    def get_avail_agent_actions(self, i: int) -> np.ndarray:
        return self.get_avail_actions()[self._agent_index(i)]

    def get_utilities(self) -> np.ndarray:
        return self._utilities

    @property
    def alive(self) -> np.ndarray:
        """bool (n_agents,): which team robots are alive (a copy)."""
        return self._alive[: self.n_agents].copy()

    def snapshot(self) -> Snapshot:
        """A read-only copy of the world now (positions, kinds, health, alive, battery, targets,
        obstacles); built on demand, so a step never pays for it."""
        targets, known, rescued = self._target_arrays()
        u, ar = self.units, self.arena
        return Snapshot(
            t=self.t,
            episode=self.episode,
            n_agents=self.n_agents,
            pos=frozen(self.pos),
            kind=frozen(u.kind, copy=False),
            radius=frozen(u.radius, copy=False),
            health=frozen(self.hp),
            max_health=frozen(u.health, copy=False),
            alive=frozen(self._alive),
            battery=frozen(self.battery),
            targets=frozen(targets),
            target_known=frozen(known),
            target_rescued=frozen(rescued),
            size=(ar.width, ar.height),
            boxes=frozen(ar.boxes, copy=False),
        )

    def get_env_info(self) -> dict[str, Any]:
        return {
            "state_shape": int(self.get_state().shape[0]),
            "obs_shape": int(self.get_obs().shape[1]),
            "n_actions": int(self.n_actions),
            "n_agents": int(self.n_agents),
            "episode_limit": int(self.episode_limit),
            "n_needs": int(self.n_needs),
            "need_names": list(self.needs.categories),
            "agent_names": list(self.agent_names),
            "agent_kinds": list(self.agent_kinds),
            "kind_names": list(robots.KIND_NAMES),
        }

    def render_frame(self, size: int = 384, needs: np.ndarray | None = None) -> np.ndarray:
        """RGB picture of the current state (``sim.render.render_env``); ``needs``: each team
        robot's needs weights (n_agents, K), drawn as bar charts with a legend."""
        from sim.render import render_env

        return render_env(self, size, needs)

    def close(self) -> None:
        pass

    def teleport(self, positions: np.ndarray) -> None:
        """Put every body (agents then opponents, (n_bodies, 2) m) at the given positions, zero
        velocities, and recompute sensing (for tests, tools and scripted set-ups)."""
        p = np.asarray(positions, dtype=np.float64)
        if p.shape != (self.n_bodies, 2):
            raise ValueError(f"teleport: expected shape {(self.n_bodies, 2)}, got {p.shape}")
        self.arena.set_positions(p)
        self.pos = self.arena.positions()
        self._refresh()
        self._invalidate()

    # ------------------------------------------------------------------ helpers
    def _check_procedural(self) -> None:
        """A ``procedural`` field this scenario would ignore is an error, not a silent no-op."""
        pr = self.config.procedural
        if pr is None:
            return
        if not self.procedural_keys:
            raise ConfigError(
                f"{self.name} is a fixed scenario: 'procedural' applies to the procedural_* "
                "scenarios only"
            )
        default = type(pr)()
        unused = [
            k
            for k in vars(pr)
            if k not in self.procedural_keys and getattr(pr, k) != getattr(default, k)
        ]
        if unused:
            raise ConfigError(
                f"{self.name}: procedural.{unused[0]} does not apply here (it uses "
                f"{sorted(self.procedural_keys)})"
            )

    def _invalidate(self) -> None:
        self._obs = None
        self._state = None
        self._avail = None

    def _agent_index(self, i: int) -> int:
        if not (0 <= int(i) < self.n_agents):
            raise IndexError(f"agent index {i} out of range 0..{self.n_agents - 1}")
        return int(i)

    def _validate(self, actions: Sequence[int] | np.ndarray) -> np.ndarray:
        a = np.asarray(actions)
        if a.ndim != 1 or a.shape[0] != self.n_agents:
            raise ActionError(
                f"expected {self.n_agents} actions (one per agent), got shape {a.shape}"
            )
        if a.dtype.kind not in "iu":
            if a.dtype.kind == "f" and np.all(np.isfinite(a)) and np.all(a == np.round(a)):
                a = a.astype(np.int64)
            else:
                raise ActionError(f"actions must be integers, got dtype {a.dtype} ({a.tolist()})")
        a = a.astype(np.int64, copy=False)
        n = self.n_actions
        rows = self.get_avail_actions().tolist()  # plain Python: faster than numpy for few agents
        for i, x in enumerate(a.tolist()):
            if x < 0 or x >= n:
                raise ActionError(
                    f"agent {i} ({self.agent_names[i]}): unknown action id {x} (valid 0..{n - 1})"
                )
            if not rows[i][x]:
                if not self._alive[i]:
                    why = "the robot is dead: only no-op (0) is available"
                elif x == ACTION_NOOP:
                    why = "no-op is only for dead robots"
                else:
                    why = "it is masked out by get_avail_actions()"
                raise ActionError(
                    f"agent {i} ({self.agent_names[i]}): action {x} "
                    f"({action_name(x)}) is not available: {why}"
                )
        return a

    def _place_bodies(self, pos: np.ndarray) -> None:
        """Episode start: every body at ``pos`` (n_bodies, 2) clipped inside the walls, enabled,
        at full health and alive; no last actions."""
        r = self.units.radius[:, None]
        pos = np.clip(pos, r, np.array([self.arena.width, self.arena.height]) - r)
        self.hp = self.units.health.copy()
        self._alive = np.ones(self.n_bodies, dtype=bool)
        self.arena.enable_all()
        self.arena.set_positions(pos)
        self.pos = pos
        self.last_actions = np.zeros(self.n_agents, dtype=np.int64)

    def _formation(self, centre: Sequence[float], n: int, cols: int, spacing: float) -> np.ndarray:
        """Start positions: ``cols`` columns centred on ``centre`` plus seeded jitter."""
        sp = self.config.spawn
        cols = max(1, cols)
        rows = int(np.ceil(n / cols))
        k = np.arange(n)
        r, c = k % rows, k // rows
        x = centre[0] + (c - (cols - 1) / 2.0) * spacing
        y = centre[1] + (r - (rows - 1) / 2.0) * spacing
        p = np.stack([x, y], axis=1)
        p += self.rng.uniform(-sp.jitter, sp.jitter, size=p.shape)
        return p

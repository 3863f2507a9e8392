"""Combat scenarios: the learning team against scripted opponents (SMAC mirrors).

One env step (``step_seconds`` of simulated time):
  1. every engaging unit (agents by action, opponents by the scripted AI) deals ``damage`` to its
     target; attacks are resolved simultaneously on the pre-move positions;
  2. survivors move (commanded velocities, pymunk collisions, ``physics_substeps`` sub-steps);
  3. kamikaze opponents within trigger reach of a live agent detonate: ``damage`` to every agent
     within ``splash_radius`` of them, and they die.

Scripted opponents follow SMAC's built-in AI idea: attack-move toward the nearest live agent and
fire at the nearest agent in reach (kamikaze units simply rush the nearest agent).

Sensing: a unit sees another within its ``sight``; obstacles block the line between two *ground*
units only (a UAV is above the obstacles, so lines to or from it are clear). Attacks need the
target in ``weapon_range`` (edge to edge) and in line of sight.

Engage actions: with ``enemy_slots: 0`` action ``6 + j`` attacks enemy j (slot j of the
observation is enemy j). With ``enemy_slots: k`` (the swarm) slot j is the j-th nearest
*visible* enemy of this agent, and action ``6 + j`` attacks that one: obs size stays bounded.
"""
from __future__ import annotations

import numpy as np

from sim import robots
from sim.actions import MOVE_DIRS, N_BASIC_ACTIONS
from sim.scenarios.base import ArenaEnv

_STEER_ANGLES = np.deg2rad([0.0, 45.0, -45.0, 90.0, -90.0])
_STEER_COS = np.cos(_STEER_ANGLES)
_STEER_SIN = np.sin(_STEER_ANGLES)


class CombatEnv(ArenaEnv):
    """Team vs scripted opponents; subclasses only name the scenario (and may re-spawn)."""

    def __init__(self, seed: int = 0, **overrides) -> None:
        self._precomputed = False
        super().__init__(seed, **overrides)

    # ------------------------------------------------------------------ setup
    def _n_engage_slots(self) -> int:
        k = self.config.enemy_slots
        return min(k, self.n_opponents) if k > 0 else self.n_opponents

    def _precompute(self) -> None:
        u, A, N = self.units, self.n_agents, self.n_bodies
        self._team = np.r_[np.zeros(A, bool), np.ones(N - A, bool)]
        self._hostile = self._team[:, None] != self._team[None, :]
        self._eye = np.eye(N, dtype=bool)
        self._rsum = u.radius[:, None] + u.radius[None, :]
        self._ground = np.nonzero(u.kind == robots.UGV)[0]
        self._is_ugv = u.kind == robots.UGV
        self._can_attack = (u.weapon == robots.RANGED) | (u.weapon == robots.MELEE)
        self._kamikaze = np.nonzero(u.weapon[A:] == robots.KAMIKAZE)[0] + A
        self._step_len = u.speed * self.dt
        self._others = np.array([[j for j in range(A) if j != i] for i in range(A)],
                                dtype=np.int64).reshape(A, max(A - 1, 0))
        self._sight_a = u.sight[:A, None]
        self._inv_size = np.array([1.0 / self.arena.width, 1.0 / self.arena.height])
        E = N - A
        enemy_raw = u.health[A:].sum() + self.config.reward.kill_bonus * E + self.config.reward.win_bonus
        self._reward_scale = self.config.reward.max_reward / enemy_raw
        self._precomputed = True

    def _opponent_positions(self) -> np.ndarray:
        sp = self.config.spawn
        return self._formation(sp.opponents, self.n_opponents, sp.opponent_columns, sp.opponent_spacing)

    def _spawn(self) -> None:
        if not self._precomputed:
            self._precompute()
        sp = self.config.spawn
        A = self.n_agents
        pos = np.concatenate([self._formation(sp.team, A, sp.team_columns, sp.spacing),
                              self._opponent_positions()])
        r = self.units.radius[:, None]
        pos = np.clip(pos, r, np.array([self.arena.width, self.arena.height]) - r)
        self.hp = self.units.health.copy()
        self._alive = np.ones(self.n_bodies, dtype=bool)
        self.battery = np.ones(A)
        for i in range(self.n_bodies):
            self.arena.set_enabled(i, True)
        self.arena.set_positions(pos)
        self.pos = pos
        self.last_actions = np.zeros(A, dtype=np.int64)
        self._opp_target = np.full(self.n_opponents, -1, dtype=np.int64)
        self._refresh()

    # ------------------------------------------------------------------ geometry
    def _refresh(self) -> None:
        """Pairwise geometry, visibility, attack reach and enemy slots for the current positions."""
        p = self.pos
        d = p[None, :, :] - p[:, None, :]              # (N, N, 2): d[i, j] = p_j - p_i
        dist = np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2)
        los = np.ones_like(dist, dtype=bool)
        g = self._ground
        if len(g) > 1 and len(self.arena.boxes):
            pg = p[g]
            los[np.ix_(g, g)] = self.arena.segments_clear(pg[:, None, :], pg[None, :, :])
        al = self._alive[:, None] & self._alive[None, :] & ~self._eye
        u = self.units
        self._d, self._dist, self._los = d, dist, los
        self._vis = al & (dist <= u.sight[:, None]) & los
        self._att = (al & self._hostile & los & self._can_attack[:, None]
                     & ((dist - self._rsum) <= u.reach[:, None]))
        A = self.n_agents
        k = self.n_actions - N_BASIC_ACTIONS
        if self.config.enemy_slots > 0:
            key = np.where(self._vis[:A, A:], dist[:A, A:], np.inf)
            order = np.argsort(key, axis=1, kind="stable")[:, :k]
            self._slot = order
            self._slot_valid = np.take_along_axis(self._vis[:A, A:], order, axis=1)
        else:
            self._slot = np.broadcast_to(np.arange(k), (A, k))
            self._slot_valid = self._vis[:A, A:]

    def _steer(self, idx: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """Ground robots: turn a desired unit direction (M, 2) by up to +-90 deg around obstacles."""
        if len(self.arena.boxes) == 0 or len(idx) == 0:
            return dirs
        p = self.pos[idx][:, None, :]                                   # (M, 1, 2)
        cx = dirs[:, 0:1] * _STEER_COS - dirs[:, 1:2] * _STEER_SIN     # (M, 5)
        cy = dirs[:, 0:1] * _STEER_SIN + dirs[:, 1:2] * _STEER_COS
        cand = np.stack([cx, cy], axis=-1)                              # (M, 5, 2)
        rad = self.units.radius[idx][:, None]
        look = (self._step_len[idx][:, None] + rad)[..., None]
        free = self.arena.points_free(p + cand * look, rad + 0.05)
        first = np.argmax(free, axis=1)
        first[~free.any(axis=1)] = 0
        return cand[np.arange(len(idx)), first]

    # ------------------------------------------------------------------ scripted opponents
    def _opponent_ai(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Attack-move: (attacker body idx, target body idx, velocities (E, 2))."""
        A = self.n_agents
        vel = np.zeros((self.n_opponents, 2))
        ea = np.nonzero(self._alive[A:])[0] + A
        if len(ea) == 0 or not self._alive[:A].any():
            return ea[:0], ea[:0], vel
        att = self._att[ea, :A]
        dist = self._dist[ea, :A]
        # SC2-style acquisition: keep shooting the acquired target while it stays in reach;
        # once it dies or leaves reach, spend a step re-acquiring the nearest one in reach
        cur = self._opp_target[ea - A]
        keep = (cur >= 0) & att[np.arange(len(ea)), np.maximum(cur, 0)]
        lost = (cur >= 0) & ~keep
        key = np.where(att, dist, np.inf)
        has = att.any(axis=1)
        nearest = np.argmin(key, axis=1)
        new_t = np.where(keep, cur, np.where(has & ~lost, nearest, -1))
        self._opp_target[ea - A] = new_t
        fire = keep | (has & ~lost)
        src = ea[fire]
        tgt = new_t[fire]
        movers = ea[~has]
        if len(movers):
            # attack-move as a group toward the centre of the live agents (like an SC2
            # attack-move order given to the whole squad): the squad keeps its spread
            live = np.nonzero(self._alive[:A])[0]
            dv = self.pos[live].mean(axis=0)[None, :] - self.pos[movers]
            kz = self.units.weapon[movers] == robots.KAMIKAZE
            if kz.any():
                # the swarm spreads its charge: the k-th live drone rushes live agent k mod n
                near = live[np.arange(int(kz.sum())) % len(live)]
                dv[kz] = self.pos[near] - self.pos[movers[kz]]
            dirs = dv / np.maximum(np.hypot(dv[:, 0], dv[:, 1]), 1e-9)[:, None]
            ground = self._is_ugv[movers]
            if ground.any():
                dirs[ground] = self._steer(movers[ground], dirs[ground])
            vel[movers - A] = dirs * self.units.speed[movers, None]
        return src, tgt, vel

    # ------------------------------------------------------------------ dynamics
    def _advance(self, a: np.ndarray) -> tuple[float, bool, bool, np.ndarray]:
        A, N, u = self.n_agents, self.n_bodies, self.units
        alive0 = self._alive.copy()
        hp0 = self.hp.copy()
        vel = np.zeros((N, 2))
        mv = (a >= 2) & (a <= 5)
        if mv.any():
            vel[:A][mv] = MOVE_DIRS[a[mv] - 2] * u.speed[:A][mv, None]
        asrc = np.nonzero(a >= N_BASIC_ACTIONS)[0]
        atgt = A + self._slot[asrc, a[asrc] - N_BASIC_ACTIONS]
        esrc, etgt, evel = self._opponent_ai()
        vel[A:] = evel
        src = np.concatenate([asrc, esrc])
        tgt = np.concatenate([atgt, etgt])
        dmg = u.damage[src]
        taken = np.bincount(tgt, weights=dmg, minlength=N)
        hp1 = np.maximum(hp0 - taken, 0.0)
        actual = hp0 - hp1
        killed = alive0 & (hp1 <= 0.0)
        # per-agent credit, shared in proportion to damage among co-attackers of a target
        share = u.damage[asrc] / np.maximum(taken[atgt], 1e-9)
        dealt = np.bincount(asrc, weights=share * actual[atgt] / u.health[atgt], minlength=A)
        kills = np.bincount(asrc, weights=share * killed[atgt], minlength=A)
        self.hp = hp1
        alive1 = hp1 > 0.0
        for i in np.nonzero(alive0 & ~alive1)[0]:
            self.arena.set_enabled(int(i), False)
        vel[~alive1] = 0.0
        self.pos = self.arena.step(vel, self.dt)
        self._alive = alive1
        if len(self._kamikaze):
            self._detonate()
        self.last_actions = a.copy()
        self._refresh()

        alive = self._alive
        enemy_kills = float(killed[A:].sum())
        won = bool(not alive[A:].any() and alive[:A].any())
        outcome = bool(not alive[A:].any() or not alive[:A].any())
        raw = actual[A:].sum() + self.config.reward.kill_bonus * enemy_kills
        reward = (raw + (self.config.reward.win_bonus if won else 0.0)) * self._reward_scale

        died = alive0[:A] & ~alive[:A]
        util = np.zeros((A, self.n_needs))
        util[:, 0] = reward / A
        util[:, 1] = (self.hp[:A] - hp0[:A]) / u.health[:A] - self.needs.death_penalty * died
        util[:, 2] = dealt
        util[:, 3] = kills
        util[~alive0[:A]] = 0.0
        return reward, outcome, won, util

    def _detonate(self) -> None:
        A, u = self.n_agents, self.units
        kz = self._kamikaze[self._alive[self._kamikaze]]
        if len(kz) == 0 or not self._alive[:A].any():
            return
        d = self.pos[None, :A, :] - self.pos[kz][:, None, :]        # (K, A, 2)
        dist = np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2)
        live = self._alive[None, :A]
        edge = dist - u.radius[kz][:, None] - u.radius[None, :A]
        trig = ((edge <= u.reach[kz][:, None]) & live).any(axis=1)
        if not trig.any():
            return
        boom = kz[trig]
        hit = (dist[trig] <= u.splash[boom][:, None]) & live
        splash = (hit * u.damage[boom][:, None]).sum(axis=0)
        self.hp[:A] = np.maximum(self.hp[:A] - splash, 0.0)
        self.hp[boom] = 0.0
        newly_dead = np.nonzero(self._alive & (self.hp <= 0.0))[0]
        self._alive[newly_dead] = False
        for i in newly_dead:
            self.arena.set_enabled(int(i), False)

    def _counters(self) -> tuple[int, int, int]:
        A = self.n_agents
        return (int((~self._alive[A:]).sum()), int(self.n_opponents), int((~self._alive[:A]).sum()))

    # ------------------------------------------------------------------ views
    def _compute_avail(self) -> np.ndarray:
        A = self.n_agents
        av = np.zeros((A, self.n_actions), dtype=np.int8)
        alive = self._alive[:A]
        av[:, 0] = ~alive
        av[:, 1] = alive
        nxt = self.pos[:A, None, :] + MOVE_DIRS[None] * self._step_len[:A, None, None]
        rad = self.units.radius[:A, None]
        inside = ((nxt[..., 0] >= rad) & (nxt[..., 0] <= self.arena.width - rad)
                  & (nxt[..., 1] >= rad) & (nxt[..., 1] <= self.arena.height - rad))
        if len(self.arena.boxes) and self._is_ugv[:A].any():
            free = self.arena.points_free(nxt, rad)
            inside = np.where(self._is_ugv[:A, None], free, inside)
        av[:, 2:6] = inside & alive[:, None]
        att = self._att[:A, A:]
        av[:, N_BASIC_ACTIONS:] = np.take_along_axis(att, self._slot, axis=1) & self._slot_valid
        return av

    def _compute_obs(self) -> np.ndarray:
        A, N = self.n_agents, self.n_bodies
        s = self._sight_a
        vis = self._vis[:A]
        F = np.empty((A, N, 8), dtype=np.float32)                     # per (observer, unit)
        F[..., 0] = vis
        F[..., 1] = self._att[:A]
        F[..., 2] = self._dist[:A] / s
        F[..., 3:5] = self._d[:A] / s[..., None]
        F[..., 5] = self.hp / self.units.health
        F[..., 6:8] = self._kind_onehot
        F *= vis[..., None]
        ar = self._arange_a[:, None]
        enemy = F[:, A:][ar, self._slot]                               # (A, slots, 8)
        ally = F[ar, self._others][..., [0, 2, 3, 4, 5, 6, 7]]         # (A, A-1, 7)
        own = np.empty((A, 6), dtype=np.float32)
        own[:, 0] = self.hp[:A] / self.units.health[:A]
        own[:, 1:3] = self.pos[:A] * self._inv_size
        own[:, 3] = self.battery
        own[:, 4:6] = self._kind_onehot[:A]
        obs = np.concatenate([self.get_avail_actions()[:, 2:6].astype(np.float32),
                              enemy.reshape(A, -1), ally.reshape(A, -1), own], axis=1)
        obs[~self._alive[:A]] = 0.0
        return obs

    def _compute_state(self) -> np.ndarray:
        A = self.n_agents
        hpf = (self.hp / self.units.health).astype(np.float32)
        xy = (self.pos * self._inv_size).astype(np.float32)
        al = np.concatenate([hpf[:A, None], xy[:A], self.battery[:, None].astype(np.float32),
                             self._kind_onehot[:A]], axis=1) * self._alive[:A, None]
        en = np.concatenate([hpf[A:, None], xy[A:], self._kind_onehot[A:]], axis=1) * self._alive[A:, None]
        return np.concatenate([al.ravel(), en.ravel(),
                               np.array([self.t / self.episode_limit], dtype=np.float32)]).astype(np.float32)


class HomogeneousLongRange(CombatEnv):
    """SMAC 3m mirror: 3 ranged UGVs vs 3 scripted ranged UGVs."""

    name = "homogeneous_long_range"


class HeterogeneousMelee(CombatEnv):
    """SMAC 2s3z mirror: 3 melee UGVs + 2 ranged UAVs vs the same, scripted."""

    name = "heterogeneous_melee"


class CloseQuartersSwarm(CombatEnv):
    """SMAC so_many_baneling mirror: 7 melee UGVs vs 32 kamikaze drones (splash on contact)."""

    name = "close_quarters_swarm"

"""Combat scenarios: the learning team against scripted opponents (SMAC mirrors).

One env step (``step_seconds`` of simulated time):
  1. every engaging unit (agents by action, opponents by the scripted AI) deals ``damage`` to its
     target; attacks are resolved simultaneously on the pre-move positions;
  2. survivors move (commanded velocities, pymunk collisions, ``physics_substeps`` sub-steps);
  3. kamikaze opponents within trigger reach of a live agent detonate: ``damage`` to every agent
     within ``splash_radius`` of them, and they die.

Scripted opponents: ``opponents.AttackMove`` (SC2 attack-move). Observation and state layout:
``combat_views.CombatViews``.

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
from sim.scenarios.combat_views import CombatViews
from sim.scenarios.geometry import GroundSightlines, Terrain
from sim.scenarios.opponents import AttackMove

_ZERO2 = (0.0, 0.0)
_ZERO4 = (0.0, 0.0, 0.0, 0.0)


class CombatEnv(ArenaEnv):
    """Team vs scripted opponents; subclasses only name the scenario (and may re-spawn)."""

    sense_on_spawn = True
    """False for the envs inside a VecEnv: the batch senses for them (CombatBatch.load), so a
    reset skips this env's own pairwise geometry (its views are then stale: never step it)"""

    # ------------------------------------------------------------------ setup
    def _n_engage_slots(self) -> int:
        k = self.config.enemy_slots
        return min(k, self.n_opponents) if k > 0 else self.n_opponents

    def _precompute(self) -> None:
        u, A, N = self.units, self.n_agents, self.n_bodies
        E = N - A
        team = np.r_[np.zeros(A, bool), np.ones(E, bool)]
        self._noeye = ~np.eye(N, dtype=bool)
        rsum = u.radius[:, None] + u.radius[None, :]
        is_ugv = u.kind == robots.UGV
        can = (u.weapon == robots.RANGED) | (u.weapon == robots.MELEE)
        # attack needs: hostile pair, attacker armed, edge distance <= reach (and the target seen)
        self._hostile_armed = (team[:, None] != team[None, :]) & can[:, None]
        self._reach_c = u.reach[:, None] + rsum  # centre-distance reach (N, N)
        self._sight_full = np.ascontiguousarray(np.broadcast_to(u.sight[:, None], (N, N)))
        self._inv_health_list = (1.0 / u.health).tolist()
        self._damage_list = u.damage.tolist()
        # velocity of every (agent, action): move actions only
        self._act_vel = np.zeros((A, self.n_actions, 2))
        self._act_vel[:, 2:6] = MOVE_DIRS[None] * u.speed[:A, None, None]
        self._act_vel_list = [[tuple(v) for v in row] for row in self._act_vel.tolist()]
        self._terrain = Terrain(self.arena, is_ugv, u.radius, self._step_len, A)
        sightlines = GroundSightlines(self.arena, is_ugv, A)
        self._sightlines = sightlines if sightlines.needed else None
        self.opponents = AttackMove(u, A, self._terrain)
        """the scripted opponents' AI (and its memory of acquired targets)"""
        self._kamikaze = self.opponents.kamikaze
        self._agent_rows_only = E > 2 * A
        self._dist_inf = np.full((N, N), np.inf)
        self._row_base_a = (np.arange(A) * N + A)[:, None]
        self._fixed_slots = self.config.enemy_slots <= 0
        k = self.n_actions - N_BASIC_ACTIONS
        self._slot = np.broadcast_to(np.arange(k), (A, k))
        self._views = CombatViews(u, A, k, self._others, self._kind_onehot, self._inv_size)
        self._noop_stop = np.array([True, False])
        self._death_penalty = self.needs.death_penalty
        enemy_raw = (
            u.health[A:].sum() + self.config.reward.kill_bonus * E + self.config.reward.win_bonus
        )
        self._reward_scale = self.config.reward.max_reward / enemy_raw
        self._n_enemies = self.n_opponents  # present this episode (procedural: drawn)

    def _opponent_positions(self) -> np.ndarray:
        sp = self.config.spawn
        return self._formation(
            sp.opponents, self.n_opponents, sp.opponent_columns, sp.opponent_spacing
        )

    def _spawn(self) -> None:
        sp = self.config.spawn
        A = self.n_agents
        self._place_bodies(
            np.concatenate(
                [
                    self._formation(sp.team, A, sp.team_columns, sp.spacing),
                    self._opponent_positions(),
                ]
            )
        )
        self.battery = np.ones(A)
        self.opponents.reset()
        self._pair_alive = None
        self._n_alive = (A, self.n_opponents)
        if self.sense_on_spawn:
            self._refresh()

    # ------------------------------------------------------------------ geometry
    def _refresh(self) -> None:
        """Pairwise geometry, visibility, attack reach and enemy slots for the current positions.
        Every (N, N) array is contiguous and every constant it meets is a full (N, N) array, so
        each op takes numpy's fast same-shape path (broadcast or strided ops cost ~4x as much)."""
        p = self.pos
        self._pos_list = pl = p.tolist()  # for the plain-Python parts of the step
        x = p[:, 0]
        y = p[:, 1]
        if self._agent_rows_only:
            # a big opponent squad: only pairs with an agent are ever used (obs rows, attack
            # reach both ways, the AI's agent columns); opponent-opponent pairs stay +inf.
            # dist[e, i] = dist[i, e] exactly (hypot(-u, -v) == hypot(u, v))
            A = self.n_agents
            dx = x[None, :] - x[:A, None]  # (A, N): dx[i, j] = x_j - x_i
            dy = y[None, :] - y[:A, None]
            dist = self._dist_inf.copy()
            np.hypot(dx, dy, out=dist[:A])
            dist[A:, :A] = dist[:A, A:].T
        else:
            dx = x[None, :] - x[:, None]  # dx[i, j] = x_j - x_i
            dy = y[None, :] - y[:, None]
            dist = np.hypot(dx, dy)
        if self._pair_alive is None:  # recomputed only when someone dies
            self._pair_alive = self._noeye & self._alive & self._alive[:, None]
            self._alive_changed()
        vis = dist <= self._sight_full
        vis &= self._pair_alive
        if self._sightlines is not None:
            self._sightlines.mask(vis, p, pl)
        att = dist <= self._reach_c
        att &= vis
        att &= self._hostile_armed
        self._dx, self._dy, self._dist, self._vis, self._att = dx, dy, dist, vis, att
        if not self._fixed_slots:
            A = self.n_agents
            k = self.n_actions - N_BASIC_ACTIONS
            key = np.where(vis[:A, A:], dist[:A, A:], np.inf)
            order = np.argsort(key, axis=1, kind="stable")[:, :k]
            self._slot = order
            flat = order + self._row_base_a  # index of (i, A + slot) in an (N, N) ravel
            self._slot_flat = flat
            self._slot_valid = vis.ravel().take(flat)

    def _alive_changed(self) -> None:
        """Per-unit constants that only change when someone dies (or at spawn)."""
        A = self.n_agents
        al = self._alive
        self._alive_list = alist = al.tolist()
        self._live_agents = [j for j in range(A) if alist[j]]
        n_a = len(self._live_agents)
        self._n_alive = (n_a, sum(alist) - n_a)
        self._views.alive_changed(al, self.battery)
        self._av_base = np.not_equal(al[:A, None], self._noop_stop).view(np.int8)
        self._alive_a4 = np.repeat(al[:A, None], 4, axis=1)

    # ------------------------------------------------------------------ dynamics
    def _advance(self, a: np.ndarray) -> tuple[float, bool, bool, np.ndarray]:
        alive0 = self._alive_list
        al = a.tolist()
        esrc, etgt, vel = self._commands(a, al)
        hp0, hp1, hit, killed, dealt, kills = self._resolve_attacks(al, esrc, etgt, alive0)
        if hit:
            self.hp = np.array(hp1)
        if killed:
            for i in killed:
                self.arena.set_enabled(i, False)
            if self.opponents.small:  # vel is a list of (vx, vy) pairs
                for i in killed:
                    vel[i] = _ZERO2
            else:
                vel[killed] = 0.0
            self._pair_alive = None
            self._alive = self.hp > 0.0
        self.pos = self.arena.step(vel, self.dt)
        if len(self._kamikaze):
            self._detonate()
        self.last_actions = a
        self._refresh()  # (recounts the living after deaths)
        n_a, n_e = self._n_alive
        won = n_e == 0 and n_a > 0
        reward = self._reward(hit, hp0, hp1, killed, won)
        util = self._team_utilities(reward, alive0, hp0, hp1, dealt, kills)
        return reward, bool(n_e == 0 or n_a == 0), bool(won), util

    def _commands(self, a: np.ndarray, al: list) -> tuple[list, list, list | np.ndarray]:
        """The opponents' attacks (attacker, target body idx lists) and every body's commanded
        velocity: the agents' from their actions, the opponents' from the AI."""
        ai = self.opponents
        if ai.small:
            esrc, etgt, evel = ai.act_small(
                self._alive_list, self._live_agents, self._att, self._dist, self._pos_list
            )
            act_vel = self._act_vel_list
            return esrc, etgt, [act_vel[i][x] for i, x in enumerate(al)] + evel
        esrc, etgt, evel = ai.act(self._alive, self._att, self._dist, self.pos)
        return (
            esrc.tolist(),
            etgt.tolist(),
            np.concatenate([self._act_vel[self._arange_a, a], evel]),
        )

    def _resolve_attacks(self, al: list, esrc: list, etgt: list, alive0: list) -> tuple:
        """Every attack of this step, simultaneous, on pre-move positions. Plain Python: a step
        has only a handful of attacks, where numpy would pay its per-call cost ~30 times
        (profiled). Returns health before / after (lists), the damaged units (sorted), the
        killed, and each agent's damage and kill credit (shared in proportion to damage among
        the co-attackers of a target)."""
        A = self.n_agents
        dmg = self._damage_list
        taken: dict[int, float] = {}  # damage per target (summed in the same order)
        attacks = []
        slot = None if self._fixed_slots else self._slot.tolist()
        for i, x in enumerate(al):
            if x >= N_BASIC_ACTIONS:
                t = A + (x - N_BASIC_ACTIONS if slot is None else slot[i][x - N_BASIC_ACTIONS])
                attacks.append((i, t))
                taken[t] = taken.get(t, 0.0) + dmg[i]
        for e, t in zip(esrc, etgt):
            taken[t] = taken.get(t, 0.0) + dmg[e]
        hp0 = self.hp.tolist()
        hp1 = hp0.copy()
        killed = []
        hit = sorted(taken)
        for t in hit:  # only damaged units change (or die)
            h = max(hp0[t] - taken[t], 0.0)
            hp1[t] = h
            if alive0[t] and h <= 0.0:
                killed.append(t)
        inv_h = self._inv_health_list
        dealt = [0.0] * A
        kills = [0.0] * A
        for i, t in attacks:
            share = dmg[i] / taken[t]
            dealt[i] = share * (hp0[t] - hp1[t]) * inv_h[t]
            if t in killed:
                kills[i] = share
        return hp0, hp1, hit, killed, dealt, kills

    def _detonate(self) -> None:
        """Kamikaze opponents in trigger reach of a live agent blow up: splash damage, they die."""
        A, u = self.n_agents, self.units
        kz = self._kamikaze[self._alive[self._kamikaze]]
        if len(kz) == 0 or not self._alive[:A].any():
            return
        d = self.pos[None, :A, :] - self.pos[kz][:, None, :]  # (K, A, 2)
        dist = np.sqrt(np.einsum("ijk,ijk->ij", d, d))
        live = self._alive[None, :A]
        edge = dist - u.radius[kz][:, None] - u.radius[None, :A]
        trig = ((edge <= u.reach[kz][:, None]) & live).any(axis=1)
        if not trig.any():
            return
        boom = kz[trig]
        hit = (dist[trig] <= u.splash[boom][:, None]) & live
        splash = (hit * u.damage[boom][:, None]).sum(axis=0)
        self.hp = self.hp.copy()
        self.hp[:A] = np.maximum(self.hp[:A] - splash, 0.0)
        self.hp[boom] = 0.0
        newly_dead = np.flatnonzero(self._alive & (self.hp <= 0.0))
        self._pair_alive = None
        self._alive = self._alive.copy()
        self._alive[newly_dead] = False
        for i in newly_dead:
            self.arena.set_enabled(int(i), False)

    def _reward(self, hit: list, hp0: list, hp1: list, killed: list, won: bool) -> float:
        """Extrinsic SMAC-style reward: enemy damage + kill bonus + win bonus, scaled."""
        A = self.n_agents
        rw = self.config.reward
        raw = 0
        for t in hit:  # == sum over all enemies: others add +0.0
            if t >= A:
                raw += hp0[t] - hp1[t]
        enemy_kills = sum(1 for k in killed if k >= A) if killed else 0
        if enemy_kills:
            raw += rw.kill_bonus * enemy_kills
        if won:
            raw += rw.win_bonus
        return raw * self._reward_scale

    def _team_utilities(
        self, reward: float, alive0: list, hp0: list, hp1: list, dealt: list, kills: list
    ) -> np.ndarray:
        """Raw need utilities (A, 4): team share, safety, damage dealt, kills (dead before: 0)."""
        A = self.n_agents
        hp_after = self.hp.tolist() if len(self._kamikaze) else hp1
        alive_after = self._alive_list
        inv_h = self._inv_health_list
        share_r = reward / A
        dp = self._death_penalty
        util = []
        for i in range(A):
            if alive0[i]:
                util += (
                    share_r,
                    (hp_after[i] - hp0[i]) * inv_h[i] - (dp if not alive_after[i] else 0.0),
                    dealt[i],
                    kills[i],
                )
            else:
                util += _ZERO4
        return np.array(util).reshape(A, 4)

    def _counters(self) -> tuple[int, int, int]:
        A = self.n_agents
        n_a, n_e = self._n_alive
        return int(self._n_enemies - n_e), int(self._n_enemies), int(A - n_a)

    # ------------------------------------------------------------------ views
    def _compute_avail(self) -> np.ndarray:
        A = self.n_agents
        av = np.empty((A, self.n_actions), dtype=np.int8)
        av[:, 0:2] = self._av_base  # no-op iff dead, stop iff alive
        mv = self._terrain.free_moves(self.pos)
        mv &= self._alive_a4
        self._moves = mv
        av[:, 2:6] = mv
        att = self._att[:A, A:]
        if self._fixed_slots:
            av[:, N_BASIC_ACTIONS:] = att  # attack implies seen
        else:
            av[:, N_BASIC_ACTIONS:] = self._att.ravel().take(self._slot_flat) & self._slot_valid
        return av

    def _invalidate(self) -> None:
        super()._invalidate()
        self._views.stale = True

    def _compute_obs(self) -> np.ndarray:
        self.get_avail_actions()  # (sets self._moves)
        if self._fixed_slots:
            return self._views.obs(
                self._vis, self._att, self._dist, self._dx, self._dy, self._moves, self.hp, self.pos
            )
        return self._views.obs(
            self._vis,
            self._att,
            self._dist,
            self._dx,
            self._dy,
            self._moves,
            self.hp,
            self.pos,
            self._slot,
            self._slot_flat,
        )

    def _compute_state(self) -> np.ndarray:
        return self._views.state(self.hp, self.pos, self.t / self.episode_limit)


class HomogeneousLongRange(CombatEnv):
    """SMAC 3m mirror: 3 ranged UGVs vs 3 scripted ranged UGVs."""

    name = "homogeneous_long_range"


class OutnumberedLongRange(CombatEnv):
    """SMAC 5m_vs_6m mirror: 5 armoured ranged UGVs vs 6 scripted ranged UGVs."""

    name = "outnumbered_long_range"


class HeterogeneousMelee(CombatEnv):
    """SMAC 2s3z mirror: 3 melee UGVs + 2 ranged UAVs vs the same, scripted."""

    name = "heterogeneous_melee"


class CloseQuartersSwarm(CombatEnv):
    """SMAC so_many_baneling mirror: 7 melee UGVs vs 32 kamikaze drones (splash on contact)."""

    name = "close_quarters_swarm"

"""Combat scenarios: the learning team against scripted opponents (SMAC mirrors).

One env step (``step_seconds`` of simulated time):
  1. every engaging unit (agents by action, opponents by the scripted AI) deals ``damage`` to its
     target; attacks are resolved simultaneously on the pre-move positions;
  2. survivors move (commanded velocities, pymunk collisions, ``physics_substeps`` sub-steps);
  3. kamikaze opponents within trigger reach of a live agent detonate: ``damage`` to every agent
     within ``splash_radius`` of them, and they die.

Scripted opponents follow SMAC's built-in AI idea (SC2 attack-move): the squad moves toward the
centre of the live agents (ground units steer round obstacles); a unit with an agent in reach
stops and fires at the nearest one, and keeps that target while it stays in reach; when its target
dies or leaves reach it spends one step re-acquiring. Kamikaze drones spread their charge (the
k-th live drone rushes live agent k mod n) and detonate on contact.

Sensing: a unit sees another within its ``sight``; obstacles block the line between two *ground*
units only (a UAV is above the obstacles, so lines to or from it are clear). Attacks need the
target in ``weapon_range`` (edge to edge) and in line of sight.

Engage actions: with ``enemy_slots: 0`` action ``6 + j`` attacks enemy j (slot j of the
observation is enemy j). With ``enemy_slots: k`` (the swarm) slot j is the j-th nearest
*visible* enemy of this agent, and action ``6 + j`` attacks that one: obs size stays bounded.
"""
from __future__ import annotations

import math

import numpy as np

from sim import robots
from sim.actions import MOVE_DIRS, N_BASIC_ACTIONS
from sim.scenarios.base import ArenaEnv

_STEER_ANGLES = np.deg2rad([0.0, 45.0, -45.0, 90.0, -90.0])
_STEER_COS = np.cos(_STEER_ANGLES)
_STEER_SIN = np.sin(_STEER_ANGLES)
_STEER_CS = list(zip(_STEER_COS.tolist(), _STEER_SIN.tolist()))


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
        E = N - A
        self._team = np.r_[np.zeros(A, bool), np.ones(E, bool)]
        self._noeye = ~np.eye(N, dtype=bool)
        rsum = u.radius[:, None] + u.radius[None, :]
        self._is_ugv = u.kind == robots.UGV
        can = (u.weapon == robots.RANGED) | (u.weapon == robots.MELEE)
        # attack needs: hostile pair, attacker armed, edge distance <= reach (and the target seen)
        self._hostile_armed = (self._team[:, None] != self._team[None, :]) & can[:, None]
        self._reach_c = u.reach[:, None] + rsum           # centre-distance reach (N, N)
        self._sight_c = u.sight[:, None]
        self._kamikaze = np.nonzero(u.weapon[A:] == robots.KAMIKAZE)[0] + A
        self._step_len = u.speed * self.dt
        self._others = np.array([[j for j in range(A) if j != i] for i in range(A)],
                                dtype=np.int64).reshape(A, max(A - 1, 0))
        self._inv_size = np.array([1.0 / self.arena.width, 1.0 / self.arena.height])
        self._inv_health = 1.0 / u.health
        self._ar_e = np.arange(E)
        # velocity of every (agent, action): move actions only
        self._act_vel = np.zeros((A, self.n_actions, 2))
        self._act_vel[:, 2:6] = MOVE_DIRS[None] * u.speed[:A, None, None]
        self._move_off = MOVE_DIRS[None] * self._step_len[:A, None, None]      # (A, 4, 2)
        # occupancy grids: ground robots avoid walls + inflated obstacles, aerial ones walls only
        keys = sorted({(bool(g), float(r)) for g, r in zip(self._is_ugv, u.radius)})
        self._grids = np.stack([self.arena.occupancy_grid(r, obstacles=g) for g, r in keys])
        self._gid = np.array([keys.index((bool(g), float(r))) for g, r in zip(self._is_ugv, u.radius)])
        self._gid_a = self._gid[:A, None]
        g = np.nonzero(self._is_ugv)[0]
        self._ground = g
        self._ground_list = g.tolist()
        self._sight_full = np.ascontiguousarray(np.broadcast_to(self._sight_c, (N, N)))
        self._agent_rows_only = E > 2 * A
        self._dist_inf = np.full((N, N), np.inf)
        self._row_base_a = (np.arange(A) * N + A)[:, None]
        self._los_needed = len(g) > 1 and len(self.arena.boxes) > 0
        if self._los_needed:
            # ground pairs i < j with at least one agent (opponent-opponent sight is unused)
            iu, ju = np.triu_indices(len(g), k=1)
            keep = g[iu] < A
            li, lj = g[iu][keep], g[ju][keep]
            self._los_i, self._los_j = li, lj
            self._los_ij = (np.concatenate((li, lj)), np.concatenate((lj, li)))
            self._los_needed = len(li) > 0
            b = self.arena.boxes
            self._box_list = [tuple(r) for r in b.tolist()]
            self._box_lo = b[None, :, 0:2]                              # (1, B, 2)
            self._box_hi = b[None, :, 2:4]
        self._fixed_slots = self.config.enemy_slots <= 0
        k = self.n_actions - N_BASIC_ACTIONS
        self._slot = np.broadcast_to(np.arange(k), (A, k))
        self._ufeat = None
        self._build_gathers()
        self._ugv_e = self._is_ugv[A:]
        self._steer_opponents = bool(self._ugv_e.any() and len(self.arena.boxes))
        self._death_penalty = self.needs.death_penalty
        self._small_ai = E <= 8 and len(self._kamikaze) == 0
        self._speed_list = u.speed.tolist()
        self._act_vel_list = [[tuple(v) for v in row] for row in self._act_vel.tolist()]
        self._kamikaze_any = len(self._kamikaze) > 0
        self._ugv_list = self._ugv_e.tolist()
        self._look_list = (self._step_len + u.radius).tolist()
        self._gid_list = self._gid.tolist()
        self._damage_list = u.damage.tolist()
        self._inv_health_list = self._inv_health.tolist()
        self._grid_lists = [g.tolist() for g in self._grids] if self._small_ai else []
        self._cell_inv = 1.0 / self.arena.CELL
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
        self._pair_alive = None
        self._n_alive = (A, self.n_opponents)
        self._refresh()

    # ------------------------------------------------------------------ geometry
    def _mask_line_of_sight(self, vis: np.ndarray, p: np.ndarray, pl: list) -> None:
        """Clear ``vis`` (N, N) in place where an obstacle blocks the line between two ground
        robots (slab test of every ground pair against every box; lines to or from a UAV pass
        above the obstacles)."""
        # broad phase: no box meets the ground robots' bounding box -> no line can be blocked
        xs = [pl[i][0] for i in self._ground_list]
        ys = [pl[i][1] for i in self._ground_list]
        lox, hix, loy, hiy = min(xs), max(xs), min(ys), max(ys)
        for x0, y0, x1, y1 in self._box_list:
            if x0 <= hix and x1 >= lox and y0 <= hiy and y1 >= loy:
                break
        else:
            return
        pi = p[self._los_i][:, None, :]
        inv = 1.0 / (p[self._los_j][:, None, :] - pi + 1e-12)         # (P, 1, 2) pairs i < j
        t1 = (self._box_lo - pi) * inv                                # (P, B, 2) slab crossings
        t2 = (self._box_hi - pi) * inv
        near = np.minimum(t1, t2)
        far = np.maximum(t1, t2)
        t_in = np.maximum(np.maximum(near[..., 0], near[..., 1]), 0.0)   # entry into box (P, B)
        t_out = np.minimum(np.minimum(far[..., 0], far[..., 1]), 1.0)    # exit
        clear = (t_out < t_in).all(axis=1)
        vis[self._los_ij] &= np.concatenate((clear, clear))

    def _refresh(self) -> None:
        """Pairwise geometry, visibility, attack reach and enemy slots for the current positions.
        Every (N, N) array is contiguous and every constant it meets is a full (N, N) array, so
        each op takes numpy's fast same-shape path (broadcast or strided ops cost ~4x as much)."""
        p = self.pos
        self._pos_list = pl = p.tolist()               # for the plain-Python parts of the step
        x = p[:, 0]
        y = p[:, 1]
        if self._agent_rows_only:
            # a big opponent squad: only pairs with an agent are ever used (obs rows, attack
            # reach both ways, the AI's agent columns); opponent-opponent pairs stay +inf.
            # dist[e, i] = dist[i, e] exactly (hypot(-u, -v) == hypot(u, v))
            A = self.n_agents
            dx = x[None, :] - x[:A, None]              # (A, N): dx[i, j] = x_j - x_i
            dy = y[None, :] - y[:A, None]
            dist = self._dist_inf.copy()
            np.hypot(dx, dy, out=dist[:A])
            dist[A:, :A] = dist[:A, A:].T
        else:
            dx = x[None, :] - x[:, None]               # dx[i, j] = x_j - x_i
            dy = y[None, :] - y[:, None]
            dist = np.hypot(dx, dy)
        if self._pair_alive is None:                   # recomputed only when someone dies
            self._pair_alive = self._noeye & self._alive & self._alive[:, None]
            self._alive_changed()
        vis = dist <= self._sight_full
        vis &= self._pair_alive
        if self._los_needed:
            self._mask_line_of_sight(vis, p, pl)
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
            flat = order + self._row_base_a                 # index of (i, A + slot) in an (N, N) ravel
            self._slot_flat = flat
            self._slot_valid = vis.ravel().take(flat)

    def _free(self, idx: np.ndarray, pts: np.ndarray) -> np.ndarray:
        """(M, C) bool: candidate points (M, C, 2) of robots ``idx`` (M,) are free for them."""
        ix, iy = self.arena.cells(pts)
        return self._grids[self._gid[idx][:, None], ix, iy]

    def _steer(self, idx: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """Ground robots: turn a desired unit direction (M, 2) by up to +-90 deg around obstacles."""
        if len(self.arena.boxes) == 0 or len(idx) == 0:
            return dirs
        look = self._step_len[idx] + self.units.radius[idx]
        p = self.pos[idx]
        ix, iy = self.arena.cells(p + dirs * look[:, None])
        blocked = ~self._grids[self._gid[idx], ix, iy]
        if not blocked.any():
            return dirs
        b = np.flatnonzero(blocked)
        dx, dy = dirs[b, 0:1], dirs[b, 1:2]
        cand = np.stack([dx * _STEER_COS - dy * _STEER_SIN, dx * _STEER_SIN + dy * _STEER_COS], axis=-1)
        free = self._free(idx[b], p[b][:, None, :] + cand * look[b][:, None, None])
        out = dirs.copy()
        out[b] = cand[np.arange(len(b)), np.argmax(free, axis=1)]    # all blocked -> straight on
        return out

    # ------------------------------------------------------------------ scripted opponents
    def _opponent_ai(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Attack-move: (attacker body idx, target body idx, velocities (E, 2))."""
        A = self.n_agents
        alive_a = self._alive[:A]
        alive_e = self._alive[A:]
        if np.count_nonzero(alive_a) == 0:
            return self._ar_e[:0], self._ar_e[:0], np.zeros((self.n_opponents, 2))
        att = self._att[A:, :A]                                   # (E, A), live pairs only
        has = att.any(axis=1)
        # SC2-style acquisition: keep shooting the acquired target while it stays in reach;
        # once it dies or leaves reach, spend a step re-acquiring the nearest one in reach
        cur = self._opp_target
        keep = (cur >= 0) & att[self._ar_e, cur]
        nearest = np.argmin(np.where(att, self._dist[A:, :A], np.inf), axis=1)
        new_t = np.where(keep, cur, np.where(has & (cur < 0), nearest, -1))
        self._opp_target = new_t
        fire = (new_t >= 0).nonzero()[0]
        # attack-move as a group toward the centre of the live agents (like an SC2 attack-move
        # order given to the whole squad): the squad keeps its spread
        live = alive_a.nonzero()[0]
        dv = self.pos[live].sum(axis=0) / len(live) - self.pos[A:]
        if len(self._kamikaze):
            # the swarm spreads its charge: the k-th live drone rushes live agent k mod n
            kz = self._kamikaze[self._alive[self._kamikaze]]
            dv[kz - A] = self.pos[live[np.arange(len(kz)) % len(live)]] - self.pos[kz]
        movers = alive_e & ~has
        dirs = dv * (movers / np.maximum(np.sqrt(np.einsum("ij,ij->i", dv, dv)), 1e-9))[:, None]
        if self._steer_opponents:
            ground = (movers & self._ugv_e).nonzero()[0]
            if len(ground):
                dirs[ground] = self._steer(ground + A, dirs[ground])
        return fire + A, new_t[fire], dirs * self.units.speed[A:, None]

    def _opponent_ai_small(self) -> tuple[list, list, list]:
        """Same rules as ``_opponent_ai`` as a plain-Python loop: for a handful of opponents
        this beats ~30 numpy calls on tiny arrays (profiled). Used when the squad is small and
        has no kamikaze units; test_sim_physics checks both give identical results.
        Returns plain lists: attacker body idx, target body idx, velocities (E pairs)."""
        A, E = self.n_agents, self.n_opponents
        alive = self._alive_list
        live = self._live_agents
        if not live:
            return [], [], [[0.0, 0.0]] * E
        att = self._att[A:, :A].tolist()
        pos = self._pos_list
        n_live = len(live)
        cx = sum([pos[j][0] for j in live]) / n_live
        cy = sum([pos[j][1] for j in live]) / n_live
        cur = self._opp_target.tolist()
        speed = self._speed_list
        steer = self._steer_opponents
        ugv = self._ugv_list
        sqrt = math.sqrt
        dist = None
        src: list[int] = []
        tgt: list[int] = []
        vel: list = []
        for e in range(E):
            c = cur[e]
            if not alive[A + e]:
                cur[e] = -1
                vel.append(_ZERO2)
                continue
            row = att[e]
            if c >= 0 and row[c]:
                src.append(A + e)
                tgt.append(c)
                vel.append(_ZERO2)
                continue
            if True in row:
                vel.append(_ZERO2)
                if c >= 0:                       # target lost: spend this step re-acquiring
                    cur[e] = -1
                    continue
                if dist is None:
                    dist = self._dist[A:, :A].tolist()
                de = dist[e]
                j = min((j for j in range(A) if row[j]), key=de.__getitem__)
                cur[e] = j
                src.append(A + e)
                tgt.append(j)
                continue
            cur[e] = -1
            px, py = pos[A + e]
            dx, dy = cx - px, cy - py
            k = 1.0 / max(sqrt(dx * dx + dy * dy), 1e-9)     # same rounding as numpy path
            dx, dy = dx * k, dy * k
            if steer and ugv[e]:
                # _steer for one robot: the first free of 0, +-45, +-90 degrees
                i = A + e
                look = self._look_list[i]
                grid = self._grid_lists[self._gid_list[i]]
                inv, pad = self._cell_inv, self.arena.PAD
                for cs, sn in _STEER_CS:
                    ux, uy = dx * cs - dy * sn, dx * sn + dy * cs
                    if grid[int((px + ux * look + pad) * inv)][int((py + uy * look + pad) * inv)]:
                        dx, dy = ux, uy
                        break
            sp = speed[A + e]
            vel.append((dx * sp, dy * sp))
        self._opp_target = np.array(cur, dtype=np.int64)
        return src, tgt, vel

    def _steer_one(self, i: int, px: float, py: float, dx: float, dy: float) -> tuple[float, float]:
        """``_steer`` for one robot, in plain Python (first free of 0, +-45, +-90 degrees)."""
        look = self._look_list[i]
        grid = self._grid_lists[self._gid_list[i]]
        inv, pad = self._cell_inv, self.arena.PAD
        for c, s in _STEER_CS:
            ux, uy = dx * c - dy * s, dx * s + dy * c
            if grid[int((px + ux * look + pad) * inv)][int((py + uy * look + pad) * inv)]:
                return ux, uy
        return dx, dy

    # ------------------------------------------------------------------ dynamics
    def _advance(self, a: np.ndarray) -> tuple[float, bool, bool, np.ndarray]:
        A, N = self.n_agents, self.n_bodies
        alive0l = self._alive_list
        al = a.tolist()
        if self._small_ai:
            esrc, etgt, evel = self._opponent_ai_small()
            act_vel = self._act_vel_list
            vel = [act_vel[i][x] for i, x in enumerate(al)] + evel
        else:
            esrc, etgt, evel = self._opponent_ai()
            esrc, etgt = esrc.tolist(), etgt.tolist()
            vel = np.concatenate([self._act_vel[self._arange_a, a], evel])
        # attack resolution, simultaneous, on pre-move positions. Plain Python: a step has only
        # a handful of attacks, where numpy would pay its per-call cost ~30 times (profiled).
        dmg = self._damage_list
        taken: dict[int, float] = {}                  # damage per target (summed in the same order)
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
        for t in hit:                                   # only damaged units change (or die)
            h = max(hp0[t] - taken[t], 0.0)
            hp1[t] = h
            if alive0l[t] and h <= 0.0:
                killed.append(t)
        # per-agent credit, shared in proportion to damage among co-attackers of a target
        inv_h = self._inv_health_list
        dealt = [0.0] * A
        kills = [0.0] * A
        for i, t in attacks:
            share = dmg[i] / taken[t]
            dealt[i] = share * (hp0[t] - hp1[t]) * inv_h[t]
            if t in killed:
                kills[i] = share
        if hit:
            self.hp = np.array(hp1)
        if killed:
            for i in killed:
                self.arena.set_enabled(i, False)
            if self._small_ai:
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
        self._refresh()                                 # (recounts the living after deaths)

        n_a, n_e = self._n_alive
        won = n_e == 0 and n_a > 0
        rw = self.config.reward
        raw = 0
        for t in hit:                                   # == sum over all enemies: others add +0.0
            if t >= A:
                raw += hp0[t] - hp1[t]
        enemy_kills = sum(1 for k in killed if k >= A)
        if enemy_kills:
            raw += rw.kill_bonus * enemy_kills
        if won:
            raw += rw.win_bonus
        reward = raw * self._reward_scale

        hp_after = self.hp.tolist() if self._kamikaze_any else hp1
        alive_after = self._alive_list
        share_r = reward / A
        dp = self._death_penalty
        util = []
        for i in range(A):
            if alive0l[i]:
                util += (share_r, (hp_after[i] - hp0[i]) * inv_h[i] - (dp if not alive_after[i] else 0.0),
                         dealt[i], kills[i])
            else:
                util += _ZERO4
        return reward, bool(n_e == 0 or n_a == 0), bool(won), np.array(util).reshape(A, 4)

    def _detonate(self) -> None:
        A, u = self.n_agents, self.units
        kz = self._kamikaze[self._alive[self._kamikaze]]
        if len(kz) == 0 or not self._alive[:A].any():
            return
        d = self.pos[None, :A, :] - self.pos[kz][:, None, :]        # (K, A, 2)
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

    def _counters(self) -> tuple[int, int, int]:
        A = self.n_agents
        n_a, n_e = self._n_alive
        return int(self.n_opponents - n_e), int(self.n_opponents), int(A - n_a)

    # ------------------------------------------------------------------ views
    def _compute_avail(self) -> np.ndarray:
        A = self.n_agents
        av = np.empty((A, self.n_actions), dtype=np.int8)
        av[:, 0:2] = self._av_base                                       # no-op iff dead, stop iff alive
        ix, iy = self.arena.cells(self.pos[:A, None, :] + self._move_off)
        mv = self._grids[self._gid_a, ix, iy]
        mv &= self._alive_a4
        self._moves = mv
        av[:, 2:6] = mv
        att = self._att[:A, A:]
        if self._fixed_slots:
            av[:, N_BASIC_ACTIONS:] = att                                # attack implies seen
        else:
            av[:, N_BASIC_ACTIONS:] = self._att.ravel().take(self._slot_flat) & self._slot_valid
        return av

    # Observation layout per agent (obs_dim = 4 + 8 * slots + 7 * (A - 1) + 6):
    #   move feats (4): north/south/east/west available
    #   enemy slot j (8): visible, attackable, dist/sight, dx/sight, dy/sight, health, ugv, uav
    #   ally k (7):       visible, dist/sight, dx/sight, dy/sight, health, ugv, uav
    #   own (6):          health, x/W, y/H, battery, ugv, uav
    # Unseen units and dead observers are zeros. obs and state are one gather each from a flat
    # float32 scratch vector of contiguous planes (reused every step; only the gathered copies are
    # handed out):
    #   moves (A, 4) | visible, attackable, dist, dx, dy, health: six (A, N) planes, already
    #   masked by visibility | unit rows (6, N): health, ugv, uav, x/W, y/H, battery (zeros for
    #   the dead) | one 0.0
    # ugv / uav of a seen unit = its visible flag (or the 0.0 cell), so they need no plane.
    def _build_gathers(self) -> None:
        A, N = self.n_agents, self.n_bodies
        k = self.n_actions - N_BASIC_ACTIONS
        self._obs_dim = 4 + 8 * k + 7 * (A - 1) + 6
        AN = A * N
        o_mv, o_vis, o_att, o_dist, o_dx, o_dy, o_hp = 0, 4 * A, 4 * A + AN, 4 * A + 2 * AN, \
            4 * A + 3 * AN, 4 * A + 4 * AN, 4 * A + 5 * AN
        o_zplane = 4 * A + 6 * AN                   # (A, N) of zeros, never written
        o_u = o_zplane + AN
        o_zero = o_u + 6 * N
        S = np.zeros(o_zero + 1, dtype=np.float32)
        self._scratch = S
        self._s_moves = S[o_mv:o_vis].reshape(A, 4)
        self._s_vis = S[o_vis:o_att].reshape(A, N)
        self._s_att = S[o_att:o_dist].reshape(A, N)
        self._s_dist = S[o_dist:o_dx].reshape(A, N)
        self._s_dx = S[o_dx:o_dy].reshape(A, N)
        self._s_dy = S[o_dy:o_hp].reshape(A, N)
        self._s_geo = S[o_dist:o_hp].reshape(3, A, N)
        self._s_hp = S[o_hp:o_zplane].reshape(A, N)
        self._s_u = S[o_u:o_zero].reshape(6, N)
        for v in (self._s_moves, self._s_vis, self._s_geo, self._s_u):
            assert np.shares_memory(v, S) and v.flags.c_contiguous
        kind = self.units.kind
        ugv = kind == robots.UGV
        uav = kind == robots.UAV
        i_ = np.arange(A)[:, None]

        def unit_block(units: np.ndarray, feats: tuple) -> np.ndarray:
            """(A, M, len(feats)) scratch indices of the pair features of units (A, M)."""
            cell = i_ * N + units
            cols = []
            for f in feats:
                if f == "ugv":
                    cols.append(np.where(ugv[units], o_vis + cell, o_zero))
                elif f == "uav":
                    cols.append(np.where(uav[units], o_vis + cell, o_zero))
                else:
                    cols.append(f + cell)
            return np.stack(cols, axis=-1)

        self._unit_block = unit_block
        # per unit u: the plane offsets of its 8 enemy-slot features (+ i * N + u gives the cell);
        # ugv / uav use the visible plane or the all-zero plane
        eb = np.empty((N, 8), dtype=np.intp)
        eb[:, :6] = [o_vis, o_att, o_dist, o_dx, o_dy, o_hp]
        eb[:, 6] = np.where(ugv, o_vis, o_zplane)
        eb[:, 7] = np.where(uav, o_vis, o_zplane)
        self._enemy_base = eb
        self._enemy_feats = (o_vis, o_att, o_dist, o_dx, o_dy, o_hp, "ugv", "uav")
        ally_feats = (o_vis, o_dist, o_dx, o_dy, o_hp, "ugv", "uav")
        g = np.empty((A, self._obs_dim), dtype=np.intp)
        g[:, :4] = o_mv + i_ * 4 + np.arange(4)
        self._enemy_cols = slice(4, 4 + 8 * k)
        enemies = np.broadcast_to(A + np.arange(k), (A, k))
        g[:, self._enemy_cols] = unit_block(enemies, self._enemy_feats).reshape(A, -1)
        o = 4 + 8 * k
        g[:, o:o + 7 * (A - 1)] = unit_block(self._others, ally_feats).reshape(A, -1)
        # unit rows: health, ugv, uav, x/W, y/H, battery; own / state order: health, x, y,
        # battery, ugv, uav
        own = np.array([0, 3, 4, 5, 1, 2])
        g[:, o + 7 * (A - 1):] = o_u + own * N + i_
        self._obs_gather = g
        self._state_gather = np.concatenate([(o_u + own * N + np.arange(A)[:, None]).ravel(),
                                             (o_u + np.array([0, 3, 4, 1, 2]) * N
                                              + np.arange(A, N)[:, None]).ravel()]).astype(np.intp)
        self._state_dim = len(self._state_gather) + 1
        isa = (1.0 / self.units.sight[:A]).astype(np.float32).astype(np.float64)
        self._inv_sight_full = np.ascontiguousarray(np.broadcast_to(isa[:, None], (A, N)))
        u0 = np.zeros((6, N))
        u0[1:3] = self._kind_onehot.T
        u0[5] = 1.0
        self._unit_const = u0                       # ugv, uav, battery rows (before alive mask)
        self._noop_stop = np.array([True, False])

    def _alive_changed(self) -> None:
        """Per-unit constants that only change when someone dies (or at spawn)."""
        A = self.n_agents
        al = self._alive
        self._alive_list = alist = al.tolist()
        self._live_agents = [j for j in range(A) if alist[j]]
        n_a = len(self._live_agents)
        self._n_alive = (n_a, sum(alist) - n_a)
        self._inv_health_alive = self._inv_health * al                   # dead -> health 0
        self._inv_size_alive = self._inv_size[:, None] * al              # (2, N), dead -> x, y 0
        np.multiply(self._unit_const[1:3], al, out=self._s_u[1:3])       # ugv, uav
        battery = self._unit_const[5].copy()
        battery[:A] = self.battery
        np.multiply(battery, al, out=self._s_u[5])
        self._av_base = np.not_equal(al[:A, None], self._noop_stop).view(np.int8)
        self._alive_a4 = np.repeat(al[:A, None], 4, axis=1)

    def _unit_rows(self) -> np.ndarray:
        """(6, N) float32 rows of the scratch: health, ugv, uav, x/W, y/H, battery (dead: 0)."""
        if self._ufeat is None:
            U = self._s_u
            np.multiply(self.hp, self._inv_health_alive, out=U[0])
            np.multiply(self.pos.T, self._inv_size_alive, out=U[3:5])
            self._ufeat = U
        return self._ufeat

    def _invalidate(self) -> None:
        super()._invalidate()
        self._ufeat = None

    def _compute_obs(self) -> np.ndarray:
        A = self.n_agents
        U = self._unit_rows()
        vis = self._s_vis
        vis[...] = self._vis[:A]
        self._s_att[...] = self._att[:A]
        inv = self._inv_sight_full
        np.multiply(self._dist[:A], inv, out=self._s_dist)
        np.multiply(self._dx[:A], inv, out=self._s_dx)
        np.multiply(self._dy[:A], inv, out=self._s_dy)
        self._s_geo *= vis
        np.multiply(vis, U[0], out=self._s_hp)
        self.get_avail_actions()
        self._s_moves[...] = self._moves
        if self._fixed_slots:
            g = self._obs_gather
        else:
            g = self._obs_gather.copy()
            cell = self._slot_flat                          # == i * N + unit: plane cell of (i, unit)
            g[:, self._enemy_cols] = (cell[:, :, None] + self._enemy_base[self._slot + A]).reshape(A, -1)
        return self._scratch.take(g)

    def _compute_state(self) -> np.ndarray:
        st = np.empty(self._state_dim, dtype=np.float32)
        self._unit_rows()
        np.take(self._scratch, self._state_gather, out=st[:-1], mode="clip")
        st[-1] = self.t / self.episode_limit
        return st


_ALLY_FEATS = [0, 2, 3, 4, 5, 6, 7]
_ZERO2 = (0.0, 0.0)
_ZERO4 = (0.0, 0.0, 0.0, 0.0)


class HomogeneousLongRange(CombatEnv):
    """SMAC 3m mirror: 3 ranged UGVs vs 3 scripted ranged UGVs."""

    name = "homogeneous_long_range"


class HeterogeneousMelee(CombatEnv):
    """SMAC 2s3z mirror: 3 melee UGVs + 2 ranged UAVs vs the same, scripted."""

    name = "heterogeneous_melee"


class CloseQuartersSwarm(CombatEnv):
    """SMAC so_many_baneling mirror: 7 melee UGVs vs 32 kamikaze drones (splash on contact)."""

    name = "close_quarters_swarm"

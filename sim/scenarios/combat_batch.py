"""The combat rules (``combat.CombatEnv``, ``opponents.AttackMove``) batched over E arenas.

``CombatBatch`` steps E envs of one combat scenario as one: every array gains a leading env axis
([E, N, 2] positions, [E, A, N] pair planes, ...) and each rule is a handful of numpy calls for
all envs at once. Physics stays per env: each env keeps its own ``Arena`` (pymunk space, fast
C-call path), stepped in one loop. Spawning is not duplicated: an episode starts with the env's
own ``reset`` (its seeded rng, formation, AI memory) and the batch copies that state in.

Why a second code path beside ``CombatEnv``: the single env is tuned for one arena (plain-Python
loops beat numpy's per-call cost on 5-10 bodies, profiled), the batch for many (numpy over E).
Every float is computed with the same operations in the same order, so a batched trajectory is
bit-identical to ``sim.make_env`` with the same seed; ``test/test_sim_vec_env.py`` checks that on
every combat scenario, across resets. The layouts (obs / state gather tables, occupancy grids,
sight-line pairs) are read from the single env's own objects, so they exist once.
"""

from __future__ import annotations

import numpy as np

from sim.actions import N_BASIC_ACTIONS
from sim.arena import ArenaBatch
from sim.scenarios.combat import CombatEnv


class CombatBatch:
    """E combat envs of one scenario (identical configs) stepped as one.

    State after ``load`` / ``advance`` (rows = envs): ``pos`` [E, N, 2], ``hp`` [E, N],
    ``alive`` [E, N], the AI's acquired ``target`` [E, O] and the sensing planes of the agents
    toward every body (``dist``, ``dx``, ``dy``, ``vis``, ``att`` [E, A, N]) and of the opponents
    toward the agents (``dist_oa``, ``att_oa`` [E, O, A]).
    """

    def __init__(self, envs: list[CombatEnv]) -> None:
        env = envs[0]
        self.envs = envs
        for e in envs:
            e.sense_on_spawn = False  # the batch senses for its envs (load)
        self.E = E = len(envs)
        u = env.units
        self.A = A = env.n_agents
        self.N = N = env.n_bodies
        self.O = O = N - A  # noqa: E741 (the opponents count, beside E, A and N)
        self.dt = env.dt
        self.limit = env.episode_limit
        self.n_actions = env.n_actions
        self.fixed_slots = env._fixed_slots
        self.k = env.n_actions - N_BASIC_ACTIONS
        # pair constants, agent rows [A, N] and opponent rows toward agents [O, A]
        self._noeye_a = env._noeye[:A]
        self._sight_a = u.sight[:A, None]
        self._sight_o = u.sight[A:, None]
        self._reach_a = env._reach_c[:A]
        self._reach_oa = env._reach_c[A:, :A]
        self._armed_a = env._hostile_armed[:A]
        self._armed_oa = env._hostile_armed[A:, :A]
        self._damage = u.damage
        self._inv_health = 1.0 / u.health
        self._act_vel = env._act_vel  # [A, n_actions, 2]
        self._terrain = env._terrain
        self._sightlines = env._sightlines
        ai = env.opponents
        self._ai_small = ai.small
        self._steer = ai._steer
        self._ugv_o = ai._ugv
        self._speed_o = u.speed[A:, None]
        self._kz = ai.kamikaze  # body indices
        self._armed_opp = [e for e in range(O) if env._hostile_armed[A + e].any()]
        self._attacker_dmg = np.concatenate([u.damage[:A], u.damage[A:][self._armed_opp]])
        self._reward_scale = np.full(E, env._reward_scale)  # per episode (procedural: drawn)
        self.n_enemies = np.full(E, env._n_enemies, dtype=np.int64)
        """opponents present in each env's episode"""
        self._kill_bonus = env.config.reward.kill_bonus
        self._win_bonus = env.config.reward.win_bonus
        self._death_penalty = env._death_penalty
        self._inv_units = env._inv_units
        # views: the single env's scratch layout, one scratch row per env
        v = env._views
        self._v = v
        off = v.offsets
        self._off = off
        L = off["size"]
        self._scratch = np.zeros((E, L), dtype=np.float32)
        row0 = np.arange(E) * L
        self._obs_gather = v._obs_gather[None] + row0[:, None, None]  # [E, A, obs_dim]
        self._state_gather = v._state_gather[None] + row0[:, None]  # [E, S - 1]
        self._row0 = row0
        self._enemy_cols = v._enemy_cols
        self._slot_base = (np.arange(A) * N + A)[:, None]  # (i, A + slot) in an (A, N) ravel
        self._unit_const = v._unit_const
        self._inv_size = env._inv_size
        self.obs_dim = v.obs_dim
        self.state_dim = v.state_dim
        self._arenas = ArenaBatch([e.arena for e in envs], self.dt)
        self.pos = np.zeros((E, N, 2))
        self.hp = np.zeros((E, N))
        self.alive = np.zeros((E, N), dtype=bool)
        self.target = np.full((E, O), -1, dtype=np.int64)
        self.hold = np.zeros(E, dtype=bool)  # the AI's stance per env (AttackMove.hold)
        self.t = np.zeros(E, dtype=np.int64)
        self.dist = np.zeros((E, A, N))
        self.dx = np.zeros((E, A, N))
        self.dy = np.zeros((E, A, N))
        self.vis = np.zeros((E, A, N), dtype=bool)
        self.att = np.zeros((E, A, N), dtype=bool)
        self.dist_oa = np.zeros((E, O, A))
        self.att_oa = np.zeros((E, O, A), dtype=bool)
        self.slot = np.broadcast_to(np.arange(self.k), (E, A, self.k)).copy()
        self.slot_valid = np.zeros((E, A, self.k), dtype=bool)

    # ------------------------------------------------------------------ episodes
    def load(self, rows: np.ndarray) -> None:
        """Copy the just-reset single envs ``rows`` into the batch and sense for them."""
        for e in rows.tolist():
            env = self.envs[e]
            self.pos[e] = env.pos
            self.hp[e] = env.hp
            self.alive[e] = env._alive
            self.target[e] = env.opponents.target
            self.hold[e] = env.opponents.hold
            self._reward_scale[e] = env._reward_scale
            self.n_enemies[e] = env._n_enemies
            self.t[e] = 0
        self._sense(rows)

    # ------------------------------------------------------------------ sensing
    def _sense(self, rows: np.ndarray | slice) -> None:
        """Pair geometry, visibility, attack reach and enemy slots of ``rows`` (CombatEnv._refresh)."""
        A = self.A
        pos, alive = self.pos[rows], self.alive[rows]
        x, y = pos[..., 0], pos[..., 1]
        dx = x[:, None, :] - x[:, :A, None]  # [M, A, N]: x_j - x_i
        dy = y[:, None, :] - y[:, :A, None]
        dist = np.hypot(dx, dy)
        pair = self._noeye_a & alive[:, :A, None] & alive[:, None, :]
        if self._sightlines is not None:
            pair &= self._clear(pos)  # symmetric, like pair
        vis = dist <= self._sight_a
        vis &= pair
        att = dist <= self._reach_a
        att &= vis
        att &= self._armed_a
        # the opponents' view of the agents: the transposed pairs (hypot is sign-symmetric)
        dist_oa = dist[:, :, A:].transpose(0, 2, 1)
        vis_oa = dist_oa <= self._sight_o
        vis_oa &= pair[:, :, A:].transpose(0, 2, 1)
        att_oa = dist_oa <= self._reach_oa
        att_oa &= vis_oa
        att_oa &= self._armed_oa
        self.dist[rows], self.dx[rows], self.dy[rows] = dist, dx, dy
        self.vis[rows], self.att[rows] = vis, att
        self.dist_oa[rows], self.att_oa[rows] = dist_oa, att_oa
        if not self.fixed_slots:
            key = np.where(vis[:, :, A:], dist[:, :, A:], np.inf)
            order = np.argsort(key, axis=2, kind="stable")[:, :, : self.k]
            self.slot[rows] = order
            self.slot_valid[rows] = np.take_along_axis(vis[:, :, A:], order, axis=2)

    def _clear(self, pos: np.ndarray) -> np.ndarray:
        """[M, A, N] bool: no box blocks the line between agent i and body j (ground pairs only;
        GroundSightlines.mask, its bounding-box broad phase included)."""
        sl = self._sightlines
        M, A, N = len(pos), self.A, self.N
        clear = np.ones((M, A, N), dtype=bool)
        g = pos[:, sl._ground]  # [M, G, 2]
        lo, hi = g.min(axis=1), g.max(axis=1)
        b = self._terrain.arena.boxes
        meet = (
            (b[:, 0] <= hi[:, 0:1])
            & (b[:, 2] >= lo[:, 0:1])
            & (b[:, 1] <= hi[:, 1:2])
            & (b[:, 3] >= lo[:, 1:2])
        ).any(axis=1)
        rows = np.flatnonzero(meet)
        if len(rows):
            p = pos[rows]
            pi = p[:, sl._i][:, :, None, :]  # [R, P, 1, 2]
            inv = 1.0 / (p[:, sl._j][:, :, None, :] - pi + 1e-12)
            t1 = (sl._box_lo - pi) * inv  # [R, P, B, 2]
            t2 = (sl._box_hi - pi) * inv
            near = np.minimum(t1, t2)
            far = np.maximum(t1, t2)
            t_in = np.maximum(np.maximum(near[..., 0], near[..., 1]), 0.0)
            t_out = np.minimum(np.minimum(far[..., 0], far[..., 1]), 1.0)
            c = (t_out < t_in).all(axis=2)  # [R, P]
            li, lj = sl._i, sl._j
            r = rows[:, None]
            clear[r, li, lj] = c
            sym = lj < A
            clear[r, lj[sym], li[sym]] = c[:, sym]
        return clear

    # ------------------------------------------------------------------ dynamics
    def advance(self, rows: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, ...]:
        """One env step of ``rows`` with valid ``actions`` [M, A] (CombatEnv._advance). Returns
        reward [M], terminal outcome [M], won [M], raw utilities [M, A, 4], enemies killed [M],
        allies dead [M]."""
        A, N = self.A, self.N
        M = len(rows)
        m = np.arange(M)
        hp0 = self.hp[rows]
        alive0 = self.alive[rows]
        pos = self.pos[rows]
        fire_t, vel_o = self._opponents(rows, alive0, pos)
        # attacks: simultaneous, on pre-move positions; damage summed per target in the single
        # env's order (agents by index, then the opponents), a dummy column N for "none"
        eng = actions >= N_BASIC_ACTIONS
        j = np.where(eng, actions - N_BASIC_ACTIONS, 0)
        if not self.fixed_slots:
            j = self.slot[rows][m[:, None], np.arange(A), j]
        tgt_a = np.where(eng, A + j, N)  # [M, A]
        dmg = self._damage
        # np.add.at adds in index order: attacker by attacker, as the single env's loop
        tgt = np.concatenate([tgt_a, fire_t[:, self._armed_opp]], axis=1).T  # [attackers, M]
        taken = np.zeros((M, N + 1))
        np.add.at(taken, (np.broadcast_to(m, tgt.shape), tgt), self._attacker_dmg[:, None])
        taken = taken[:, :N]
        hp1 = np.maximum(hp0 - taken, 0.0)
        killed = alive0 & (hp1 <= 0.0)
        # each attacker's share of its target's damage and kill
        tc = np.minimum(tgt_a, N - 1)
        mc = m[:, None]
        share = dmg[:A] / np.where(eng, taken[mc, tc], 1.0)
        lost = (hp0 - hp1)[mc, tc]
        dealt = np.where(eng, share * lost * self._inv_health[tc], 0.0)
        kills = np.where(eng & killed[mc, tc], share, 0.0)
        alive = alive0 & ~killed
        vel = np.concatenate([self._act_vel[np.arange(A), actions], vel_o], axis=1)  # [M, N, 2]
        vel[killed] = 0.0
        # physics: each env's own pymunk space
        self._disable(rows, killed)
        pos = self._arenas.step(rows, vel)
        hp = hp1
        if len(self._kz):
            hp, alive = self._detonate(rows, pos, hp, alive)
        self.pos[rows], self.hp[rows], self.alive[rows] = pos, hp, alive
        self.t[rows] += 1
        self._sense(rows)
        n_a = alive[:, :A].sum(axis=1)
        n_e = alive[:, A:].sum(axis=1)
        won = (n_e == 0) & (n_a > 0)
        # extrinsic reward: enemy damage by attacks + kill bonus + win bonus, scaled
        lost_e = np.ascontiguousarray((hp0 - hp1)[:, A:].T)  # [O, M]: sum in body order
        raw = (
            lost_e.sum(axis=0)
            + self._kill_bonus * killed[:, A:].sum(axis=1)
            + self._win_bonus * won
        )
        reward = raw * self._reward_scale[rows]
        # utilities (CombatEnv._team_utilities): team share, safety, damage dealt, kills
        a0 = alive0[:, :A]
        safety = (hp[:, :A] - hp0[:, :A]) * self._inv_health[:A] - np.where(
            alive[:, :A], 0.0, self._death_penalty
        )
        share_r = np.broadcast_to((reward / A)[:, None], (M, A))
        util = np.where(a0[..., None], np.stack([share_r, safety, dealt, kills], axis=-1), 0.0)
        outcome = (n_e == 0) | (n_a == 0)
        return reward, outcome, won, util, self.n_enemies[rows] - n_e, A - n_a

    def _opponents(
        self, rows: np.ndarray, alive: np.ndarray, pos: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The attack-move AI (AttackMove.act / act_small) for ``rows``: each opponent's target
        (agent index, or N: none) [M, O] and its velocity [M, O, 2]; updates its memory."""
        A, N = self.A, self.N
        att = self.att_oa[rows]  # [M, O, A]
        live_a = alive[:, :A]
        n_live = live_a.sum(axis=1)
        anyone = n_live > 0
        has = att.any(axis=2)
        cur = self.target[rows]
        M = len(rows)
        keep = (cur >= 0) & att[np.arange(M)[:, None], np.arange(self.O), np.maximum(cur, 0)]
        nearest = np.argmin(np.where(att, self.dist_oa[rows], np.inf), axis=2)
        new_t = np.where(keep, cur, np.where(has & (cur < 0), nearest, -1))
        new_t = np.where(anyone[:, None], new_t, cur)  # nobody to fight: unchanged
        self.target[rows] = new_t
        fire_t = np.where((new_t >= 0) & anyone[:, None], new_t, N)
        # attack-move toward the centre of the live agents (kamikazes: the k-th live drone
        # rushes live agent k mod n)
        cen = (
            np.where(live_a[..., None], pos[:, :A], 0.0).sum(axis=1)
            / np.maximum(n_live, 1)[:, None]
        )
        dv = cen[:, None, :] - pos[:, A:]  # [M, O, 2]
        if len(self._kz):
            kz = self._kz
            lkz = alive[:, kz]
            rank = np.cumsum(lkz, axis=1) - 1
            order = np.argsort(~live_a, axis=1, kind="stable")  # live agents first
            tgt = np.take_along_axis(order, rank % np.maximum(n_live, 1)[:, None], axis=1)
            rush = np.take_along_axis(pos, tgt[..., None], axis=1) - pos[:, kz]
            dv[:, kz - A] = np.where(lkz[..., None], rush, dv[:, kz - A])
        movers = alive[:, A:] & ~has & anyone[:, None] & ~self.hold[rows][:, None]
        if self._ai_small:
            sq = dv[..., 0] * dv[..., 0] + dv[..., 1] * dv[..., 1]
        else:
            sq = np.einsum("...i,...i->...", dv, dv)
        dirs = dv * (1.0 / np.maximum(np.sqrt(sq), 1e-9))[..., None]
        if self._steer:
            r, o = np.nonzero(movers & self._ugv_o)
            if len(r):
                dirs[r, o] = self._terrain.steer(o + A, pos[r, A + o], dirs[r, o])
        vel = np.where(movers[..., None], dirs * self._speed_o, 0.0)
        return fire_t, vel

    def _detonate(
        self, rows: np.ndarray, pos: np.ndarray, hp: np.ndarray, alive: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Kamikazes in trigger reach of a live agent blow up (CombatEnv._detonate)."""
        A = self.A
        kz = self._kz
        u = self.envs[0].units
        # only live kamikazes of envs with a live agent can trigger: work on those (env, drone) pairs
        pe, pk = np.nonzero(alive[:, kz] & alive[:, :A].any(axis=1)[:, None])
        if len(pe) == 0:
            return hp, alive
        b = kz[pk]  # body index of each pair
        live = alive[pe, :A]  # [P, A]
        d = pos[pe, :A, :] - pos[pe, b][:, None, :]  # [P, A, 2]
        dist = np.sqrt(np.einsum("...i,...i->...", d, d))  # [P, A]
        edge = dist - u.radius[b][:, None] - u.radius[None, :A]
        trig = ((edge <= u.reach[b][:, None]) & live).any(axis=1)  # [P]
        if not trig.any():
            return hp, alive
        boom = np.zeros((len(pos), len(kz)), dtype=bool)
        boom[pe[trig], pk[trig]] = True
        hit = (dist <= u.splash[b][:, None]) & live & trig[:, None]
        splash = np.zeros((len(pos), len(kz), A))
        splash[pe, pk] = hit * u.damage[b][:, None]
        splash = splash.sum(axis=1)  # [M, A]: drones in body order
        hp = hp.copy()
        hp[:, :A] = np.maximum(hp[:, :A] - splash, 0.0)
        hp[:, kz] = np.where(boom, 0.0, hp[:, kz])
        dead = alive & (hp <= 0.0)
        self._disable(rows, dead)
        return hp, alive & ~dead

    def _disable(self, rows: np.ndarray, dead: np.ndarray) -> None:
        """Bodies ``dead`` [M, N] of the envs ``rows`` collide with nothing from now on."""
        k, i = np.nonzero(dead)
        envs = self.envs
        for e, b in zip(np.asarray(rows)[k].tolist(), i.tolist()):
            envs[e].arena.set_enabled(b, False)

    # ------------------------------------------------------------------ views
    def views(self, rows: np.ndarray | slice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """obs float32 [M, A, obs_dim], state float32 [M, S], avail int8 [M, A, n_actions] of
        ``rows`` (CombatViews.obs / .state and CombatEnv._compute_avail, same scratch layout)."""
        A, N = self.A, self.N
        alive = self.alive[rows]
        hp, pos = self.hp[rows], self.pos[rows]
        vis, att, dist = self.vis[rows], self.att[rows], self.dist[rows]
        M = len(alive)
        # avail: no-op iff dead, stop iff alive, free compass moves, attackable slots
        av = np.empty((M, A, self.n_actions), dtype=np.int8)
        la = alive[:, :A]
        av[..., 0] = ~la
        av[..., 1] = la
        moves = self._terrain.free_moves(pos)
        moves &= la[..., None]
        av[..., 2:6] = moves
        if self.fixed_slots:
            av[..., N_BASIC_ACTIONS:] = att[:, :, A:]
        else:
            slot = self.slot[rows]
            av[..., N_BASIC_ACTIONS:] = (
                np.take_along_axis(att[:, :, A:], slot, axis=2) & self.slot_valid[rows]
            )
        # the scratch planes of every env
        S = self._scratch[:M]
        off = self._off
        AN = A * N

        def plane(name: str, n: int = 1) -> np.ndarray:
            o = off[name]
            return (
                S[:, o : o + n * AN].reshape(M, n, A, N)
                if n > 1
                else S[:, o : o + AN].reshape(M, A, N)
            )

        S[:, off["moves"] : off["vis"]] = moves.reshape(M, 4 * A)
        s_vis = plane("vis")
        s_vis[...] = vis
        plane("att")[...] = att
        inv = self._v._inv_sight_full
        np.multiply(dist, inv, out=plane("dist"))
        np.multiply(self.dx[rows], inv, out=plane("dx"))
        np.multiply(self.dy[rows], inv, out=plane("dy"))
        geo = plane("dist", 3)
        geo *= s_vis[:, None]
        U = S[:, off["units"] : off["units"] + 6 * N].reshape(M, 6, N)
        np.multiply(hp, self._inv_health * alive, out=U[:, 0])
        np.multiply(
            pos.transpose(0, 2, 1), self._inv_size[:, None] * alive[:, None, :], out=U[:, 3:5]
        )
        np.multiply(self._unit_const[1:3], alive[:, None, :], out=U[:, 1:3])
        np.multiply(self._unit_const[5], alive, out=U[:, 5])  # battery 1 (combat)
        np.multiply(s_vis, U[:, 0:1], out=plane("hp"))
        flat = self._scratch.reshape(-1)
        g = self._obs_gather[:M]
        if not self.fixed_slots:
            g = g.copy()
            slot = self.slot[rows]
            g[:, :, self._enemy_cols] = (
                slot[..., None]
                + self._slot_base[None, :, :, None]
                + self._v._enemy_base[slot + A]
                + self._row0[:M, None, None, None]
            ).reshape(M, A, -1)
        obs = flat.take(g)
        st = np.empty((M, self.state_dim), dtype=np.float32)
        st[:, :-1] = flat.take(self._state_gather[:M])
        st[:, -1] = self.t[rows] / self.limit
        return obs, st, av

"""Cooperative mission (non-combat): UAVs scout, UGVs rescue, everyone watches its battery.

- ``n_targets`` targets are hidden at seeded random free spots. A target becomes *known* to the
  whole team (relayed) once a UAV has it within its sight, or a UGV within
  ``ugv_discover_range`` with line of sight (obstacles block ground sensing).
- A UGV whose edge comes within ``rescue_radius`` of a known target rescues it. UAVs cannot
  rescue. ``enemies_killed`` = targets rescued, ``battle_won`` = all rescued before the limit.
- Action ``6 + j`` = go to target j (available once j is known and not yet rescued): the robot
  heads straight for it (ground robots steer round obstacles).
- Battery (fraction of capacity): moving costs ``battery_drain`` per step, idling costs half of it
  for a UAV (hovering) and nothing for a UGV; within ``station_radius`` of the charging station
  a robot regains ``charge_rate`` per step. An empty battery disables the robot for good (dead).
- Reward (scaled so the episode max is ``max_reward``): ``discover_bonus`` per target found,
  ``kill_bonus`` per target rescued, ``win_bonus`` when all are rescued.
"""

from __future__ import annotations

import numpy as np

from sim import robots, robustness
from sim.actions import MOVE_DIRS, N_BASIC_ACTIONS
from sim.config import ConfigError
from sim.scenarios.base import ArenaEnv
from sim.scenarios.geometry import Terrain
from sim.scenarios.schema import MissionConfig


class CooperativeMission(ArenaEnv):
    """UGV/UAV search and rescue with batteries and a charging station."""

    name = "cooperative_mission"
    _randomised = None  # this episode's RobustnessConfig when it varies anything

    @property
    def mission(self) -> MissionConfig:
        """The scenario config's ``mission`` section (targets, station, batteries)."""
        m = self.config.mission
        if m is None:
            raise ConfigError("cooperative_mission needs a 'mission' section")
        return m

    @property
    def station(self) -> np.ndarray:
        """This episode's charging station centre (2,), m (a copy)."""
        return self._station.copy()

    def _n_engage_slots(self) -> int:
        return self.mission.n_targets

    def _precompute(self) -> None:
        A, u = self.n_agents, self.units
        if self.n_opponents:
            raise ConfigError("cooperative_mission has no opponents")
        self._is_ugv = u.kind[:A] == robots.UGV
        self._inv_diag = 1.0 / float(np.hypot(self.arena.width, self.arena.height))
        self._station = np.array(self.mission.station, dtype=np.float64)
        self._team_centre = self.config.spawn.team  # (procedural: drawn per episode)
        self.target_region = self.mission.target_region
        """this episode's target region (xmin, ymin, xmax, ymax)"""
        rw = self.config.reward
        T = self.mission.n_targets
        self._reward_scale = rw.max_reward / (
            T * (rw.discover_bonus + rw.kill_bonus) + rw.win_bonus
        )
        self._discover_range = np.where(self._is_ugv, self.mission.ugv_discover_range, u.sight[:A])
        self._terrain = Terrain(self.arena, self._is_ugv, u.radius, self._step_len, A)
        self._step_len_list = self._step_len.tolist()
        self._ground_los = bool(self._is_ugv.any() and len(self.arena.boxes))
        self._radius_col = u.radius[:A, None]
        self._move_dirs = [(0.0, 0.0)] * self.n_actions  # action id -> direction
        for k, d in enumerate(MOVE_DIRS.tolist()):
            self._move_dirs[2 + k] = tuple(d)
        self._is_ugv_list = self._is_ugv.tolist()
        self._drain_list = u.drain[:A].tolist()
        self._speed_list = u.speed[:A].tolist()
        self._build_obs_gather()

    # ------------------------------------------------------------------ episode
    def _spawn(self) -> None:
        m, sp, A = self.mission, self.config.spawn, self.n_agents
        pos = self._formation(self._team_centre, A, sp.team_columns, sp.spacing)
        self.targets = self._sample_targets(m)
        self.known = np.zeros(m.n_targets, dtype=bool)
        self.rescued = np.zeros(m.n_targets, dtype=bool)
        self.battery = self.rng.uniform(m.start_battery[0], m.start_battery[1], size=A)
        self._place_bodies(pos)
        self._ugv_alive = (self._is_ugv & self._alive)[:, None]
        self._n_rescued = 0
        self._n_dead = 0
        self._refresh()
        self._discover()
        rb = self.config.robustness
        self._randomised = rb if rb and rb.varies() else None
        if self._randomised:
            robustness.begin_episode(self, self._randomised)

    def _sample_targets(self, m: MissionConfig) -> np.ndarray:
        x0, y0, x1, y1 = self.target_region
        out: list[np.ndarray] = []
        for _ in range(10000):
            p = self.rng.uniform((x0, y0), (x1, y1))
            if not self.arena.points_free(p[None], 1.2)[0]:
                continue
            if any(np.hypot(*(p - q)) < 3.0 for q in out):
                continue
            out.append(p)
            if len(out) == m.n_targets:
                return np.array(out)
        raise ConfigError("cooperative_mission: cannot place the targets (region too small?)")

    # ------------------------------------------------------------------ geometry
    def _refresh(self) -> None:
        p = self.pos
        self._d = p[None, :, :] - p[:, None, :]
        self._dist = np.sqrt(self._d[..., 0] ** 2 + self._d[..., 1] ** 2)
        self._td = self.targets[None, :, :] - p[:, None, :]  # (A, T, 2)
        self._tdist = np.sqrt(self._td[..., 0] ** 2 + self._td[..., 1] ** 2)
        los = np.ones(self._tdist.shape, dtype=bool)
        if self._ground_los:
            # line of sight only matters where _discover can use it: a live UGV within its
            # discover range of a target not yet known (elsewhere it is left True, unused).
            # The slab test is elementwise, so testing just those pairs gives the same values.
            need = (self._tdist <= self._discover_range[:, None]) & ~self.known[None, :]
            need &= self._ugv_alive
            if need.any():
                ii, jj = np.nonzero(need)
                los[ii, jj] = self.arena.segments_clear(p[ii], self.targets[jj])
        self._tlos = los
        reach = (self._tdist - self._radius_col) <= self.mission.rescue_radius
        reach &= self._ugv_alive  # == & is_ugv & alive
        self._reach = reach

    def _discover(self) -> np.ndarray:
        """Mark targets seen this step as known; return (A, T) bool of who saw a new one."""
        seen = (self._tdist <= self._discover_range[:, None]) & self._tlos & self._alive[:, None]
        new = seen & ~self.known[None, :]
        self.known |= seen.any(axis=0)
        return new

    # ------------------------------------------------------------------ dynamics
    def _advance(self, a: np.ndarray) -> tuple[float, bool, bool, np.ndarray]:
        # per-robot work in plain Python (a handful of robots: ~20 numpy calls on (A,)-arrays
        # cost more); same float operations in the same order as the numpy form
        if self._randomised:
            a = robustness.applied_actions(self, a, self._randomised)
        al = a.tolist()
        alive0 = self._alive.tolist()
        bat0 = self.battery.tolist()
        vel, alive1, bat1 = self._drive(self._headings(al), alive0)
        rb = self._randomised
        if rb and rb.standin_bases:
            self.pos = robustness.standin_step(self, al, alive1)
        else:
            if rb and rb.base_motion:
                vel = robustness.base_velocities(self, vel)
            self.pos = self.arena.step(vel, self.dt)
        self.last_actions = a.copy()
        self._refresh()
        if self._randomised:
            robustness.draw_obs_noise(self, self._randomised)
        reward, won, progress = self._score()
        self._n_dead = self.n_agents - sum(alive1)
        util = self._team_utilities(reward, alive0, alive1, bat0, bat1, progress)
        return reward, won or not any(alive1), won, util

    def _headings(self, al: list) -> list:
        """Commanded direction (dx, dy) per agent: a compass move, or straight for its target
        (ground robots steer round obstacles; no overshoot: the last step is shortened)."""
        dirs = [self._move_dirs[x] for x in al]
        go = [i for i, x in enumerate(al) if x >= N_BASIC_ACTIONS]
        if not go:
            return dirs
        td = self._td.tolist()
        tdist = self._tdist.tolist()
        step_len = self._step_len_list
        for i in go:
            j = al[i] - N_BASIC_ACTIONS
            dvx, dvy = td[i][j]
            dd = max(tdist[i][j], 1e-9)
            dx, dy = dvx / dd, dvy / dd
            if dd < step_len[i]:  # do not overshoot the target
                f = dd / step_len[i]
                dx, dy = dx * f, dy * f
            dirs[i] = (dx, dy)
        ground = [i for i in go if self._is_ugv_list[i]]
        if ground and self._terrain.has_obstacles:
            idx = np.array(ground)
            d = np.array([dirs[i] for i in ground])
            norm = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]  # steer keeps the length
            steered = (self._terrain.steer(idx, self.pos[idx], d / norm) * norm).tolist()
            for i, s in zip(ground, steered):
                dirs[i] = s
        return dirs

    def _drive(self, dirs: list, alive0: list) -> tuple[list, list, list]:
        """Battery drain and charging, deaths by an empty battery, and the velocities of the
        survivors. Returns velocities, alive after, battery after (lists)."""
        m = self.mission
        at_station = (np.hypot(*(self.pos - self._station).T) <= m.station_radius).tolist()
        bat = self.battery.tolist()
        drain_l, is_ugv, speed = self._drain_list, self._is_ugv_list, self._speed_list
        charge = m.charge_rate
        alive1 = []
        vel = []
        for i in range(self.n_agents):
            dx, dy = dirs[i]
            moving = (abs(dx) + abs(dy)) > 0
            drain = drain_l[i] * (1.0 if moving else (0.0 if is_ugv[i] else 0.5))
            b = bat[i] - drain * (1.0 if alive0[i] else 0.0)
            if at_station[i] and alive0[i]:
                b = min(b + charge, 1.0)
            b = max(b, 0.0)
            bat[i] = b
            alive = alive0[i] and b > 0.0
            alive1.append(alive)
            if alive0[i] and not alive:
                self.arena.set_enabled(i, False)
            k = 1.0 if alive else 0.0
            sp = speed[i]
            vel.append((dx * sp * k, dy * sp * k))
        self.battery = np.array(bat)
        alive_a = np.array(alive1)
        self._alive = alive_a
        self._ugv_alive = (self._is_ugv & alive_a)[:, None]
        return vel, alive1, bat

    def _score(self) -> tuple[float, bool, list]:
        """Discoveries and rescues after the move: the extrinsic reward, whether all targets are
        rescued, and each agent's progress credit (shared among co-discoverers / co-rescuers)."""
        A, T = self.n_agents, self.mission.n_targets
        new_seen = self._discover()
        reach = self._reach & (self.known & ~self.rescued)[None, :]
        # most steps nobody discovers or rescues anything: then every count and credit is 0.0
        any_seen = bool(new_seen.any())
        any_reach = bool(reach.any())
        if any_reach:
            new_rescue = reach.any(axis=0)
            self.rescued |= new_rescue
            n_resc = float(new_rescue.sum())
            self._n_rescued = int(self.rescued.sum())
        else:
            n_resc = 0.0
        n_disc = float(new_seen.any(axis=0).sum()) if any_seen else 0.0
        won = bool(self.rescued.all())
        rw = self.config.reward
        reward = (
            rw.discover_bonus * n_disc + rw.kill_bonus * n_resc + (rw.win_bonus if won else 0.0)
        ) * self._reward_scale
        if any_seen or any_reach:
            disc_credit = (new_seen / np.maximum(new_seen.sum(axis=0), 1)).sum(axis=1)
            resc_credit = (reach / np.maximum(reach.sum(axis=0), 1)).sum(axis=1)
            progress = ((disc_credit + resc_credit) / T).tolist()
        else:
            progress = [0.0] * A  # == (0.0 + 0.0) / T
        return reward, won, progress

    def _team_utilities(
        self, reward: float, alive0: list, alive1: list, bat0: list, bat1: list, progress: list
    ) -> np.ndarray:
        """Raw need utilities (A, n_needs): team share, safety (death penalty when the battery
        runs flat), energy (the reduction of the battery drive max(0, reserve - b); reserve 1:
        the battery change), progress; agents dead before the step get zeros."""
        A, K = self.n_agents, self.n_needs
        share = reward / A
        dp = -self.needs.death_penalty
        res = self.needs.energy_reserve
        pad = [0.0] * (K - 4)
        util = []
        for i in range(A):
            if alive0[i]:
                if res >= 1.0:
                    energy = bat1[i] - bat0[i]  # D(b0) - D(b1) for D(b) = 1 - b, as the old floats
                else:
                    energy = max(0.0, res - bat0[i]) - max(0.0, res - bat1[i])
                util += (share, dp * (0.0 if alive1[i] else 1.0), energy, progress[i])
                util += pad
            else:
                util += [0.0] * K
        return np.array(util).reshape(A, K)

    def _counters(self) -> tuple[int, int, int]:
        return self._n_rescued, self.mission.n_targets, self._n_dead

    def _target_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.targets, self.known, self.rescued

    # ------------------------------------------------------------------ views
    def _compute_avail(self) -> np.ndarray:
        A = self.n_agents
        av = np.zeros((A, self.n_actions), dtype=np.int8)
        alive = self._alive
        av[:, 0] = ~alive
        av[:, 1] = alive
        av[:, 2:6] = self._terrain.free_moves(self.pos) & alive[:, None]
        av[:, N_BASIC_ACTIONS:] = (self.known & ~self.rescued)[None, :] & alive[:, None]
        return av

    # Observation: one gather from a float32 scratch of contiguous rows / planes (reused every
    # step; only the gathered copy is handed out); a dead agent's row gathers the 0.0 cell.
    def _build_obs_gather(self) -> None:
        A, T = self.n_agents, self.mission.n_targets
        sizes = [
            ("mv", 4 * A),
            ("known", T),
            ("resc", T),
            ("rp", A * T),
            ("td", A * T),
            ("tx", A * T),
            ("ty", A * T),
            ("alive", A),
            ("ad", A * A),
            ("ax", A * A),
            ("ay", A * A),
            ("bat", A),
            ("kind", 2 * A),
            ("xy", 2 * A),
            ("obat", A),
            ("okind", 2 * A),
            ("st", A),
            ("sx", A),
            ("sy", A),
            ("zero", 1),
        ]
        off, o = {}, 0
        for name, n in sizes:
            off[name] = o
            o += n
        S = np.zeros(o, dtype=np.float32)
        v = {name: S[off[name] : off[name] + n] for name, n in sizes}
        self._o_mv = v["mv"].reshape(A, 4)
        self._o_known, self._o_resc = v["known"], v["resc"]
        self._o_rp = v["rp"].reshape(A, T)
        self._o_td, self._o_tx, self._o_ty = (v[k].reshape(A, T) for k in ("td", "tx", "ty"))
        self._o_alive = v["alive"]
        self._o_ad, self._o_ax, self._o_ay = (v[k].reshape(A, A) for k in ("ad", "ax", "ay"))
        self._o_pair3 = S[off["ad"] : off["ad"] + 3 * A * A].reshape(3, A, A)
        self._o_bat, self._o_kind = v["bat"], v["kind"].reshape(2, A)
        self._o_xy, self._o_obat = v["xy"].reshape(2, A), v["obat"]
        v["okind"].reshape(2, A)[...] = self._kind_onehot[:A].T  # constant
        self._o_st, self._o_sx, self._o_sy = v["st"], v["sx"], v["sy"]
        self._o_scratch = S
        self._o_zero = off["zero"]
        i_ = np.arange(A)[:, None]
        j_ = np.arange(T)[None, :]
        tcols = np.stack(
            np.broadcast_arrays(
                off["known"] + j_,
                off["resc"] + j_,
                off["rp"] + i_ * T + j_,
                off["td"] + i_ * T + j_,
                off["tx"] + i_ * T + j_,
                off["ty"] + i_ * T + j_,
            ),
            axis=-1,
        ).reshape(A, -1)
        k_ = self._others
        acols = np.stack(
            [
                off["alive"] + k_,
                off["ad"] + i_ * A + k_,
                off["ax"] + i_ * A + k_,
                off["ay"] + i_ * A + k_,
                off["bat"] + k_,
                off["kind"] + k_,
                off["kind"] + A + k_,
            ],
            axis=-1,
        ).reshape(A, -1)
        own = np.concatenate(
            [
                off["alive"] + i_,
                off["xy"] + i_,
                off["xy"] + A + i_,
                off["obat"] + i_,
                off["okind"] + i_,
                off["okind"] + A + i_,
                off["st"] + i_,
                off["sx"] + i_,
                off["sy"] + i_,
            ],
            axis=1,
        )
        g = np.concatenate([off["mv"] + i_ * 4 + np.arange(4), tcols, acols, own], axis=1).astype(
            np.intp
        )
        self._o_gather = g
        self._kind_onehot_a_t = np.ascontiguousarray(self._kind_onehot[: self.n_agents].T)
        self._inv_w, self._inv_h = float(self._inv_size[0]), float(self._inv_size[1])
        self._inv_size_col = self._inv_size[:, None]

    def _compute_obs(self) -> np.ndarray:
        if self._randomised and self._randomised.obs_pos_noise:
            return robustness.noisy_observation(self)
        return self._observe()

    def _observe(self) -> np.ndarray:
        alive = self._alive
        known, rescued = self.known, self.rescued
        pend = known & ~rescued  # (T,)
        self._o_known[...] = known
        self._o_resc[...] = rescued
        np.logical_and(self._reach, pend, out=self._o_rp, casting="unsafe")
        np.multiply(self._tdist * self._inv_diag, pend, out=self._o_td)
        td = self._td
        np.multiply(td[..., 0] * self._inv_w, pend, out=self._o_tx)
        np.multiply(td[..., 1] * self._inv_h, pend, out=self._o_ty)
        al = self._o_alive
        al[...] = alive
        np.multiply(self._dist, self._inv_diag, out=self._o_ad)
        d = self._d
        np.multiply(d[..., 0], self._inv_w, out=self._o_ax)
        np.multiply(d[..., 1], self._inv_h, out=self._o_ay)
        self._o_pair3 *= al
        np.multiply(self.battery, alive, out=self._o_bat)
        np.multiply(self._kind_onehot_a_t, alive, out=self._o_kind)
        np.multiply(self.pos.T, self._inv_size_col, out=self._o_xy)
        self._o_obat[...] = self.battery
        sd = self._station - self.pos
        np.multiply(np.hypot(sd[:, 0], sd[:, 1]), self._inv_diag, out=self._o_st)
        np.multiply(sd[:, 0], self._inv_w, out=self._o_sx)
        np.multiply(sd[:, 1], self._inv_h, out=self._o_sy)
        self._o_mv[...] = self.get_avail_actions()[:, 2:6]
        g = self._o_gather
        if not alive.all():
            g = np.where(alive[:, None], g, self._o_zero)
        return self._o_scratch.take(g)

    def _compute_state(self) -> np.ndarray:
        A = self.n_agents
        al = (
            np.concatenate(
                [
                    self._alive[:, None],
                    self.pos * self._inv_size,
                    self.battery[:, None],
                    self._kind_onehot[:A],
                ],
                axis=1,
            )
            * self._alive[:, None]
        )
        tg = np.concatenate(
            [
                self.known[:, None],
                self.rescued[:, None],
                self.targets * self._inv_size * self.known[:, None],
            ],
            axis=1,
        )
        return np.concatenate([al.ravel(), tg.ravel(), [self.t / self.episode_limit]]).astype(
            np.float32
        )

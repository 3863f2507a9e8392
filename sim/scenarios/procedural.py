"""Procedural combat scenarios: every episode draws its start from its seed, as SMACv2 does, so a
memorised plan (open-loop: agent id + time step) no longer wins.

Per episode, from the env's seeded rng, in this order:
  1. the opponents: a count (uniform in ``procedural.opponents.count``) and each one's unit type
     (``types``: probabilities). The scenario's ``opponents`` squads are the *pool*: one body per
     possible opponent, at most that many of each type; a draw over a cap is redrawn. Bodies of
     the pool that are not drawn are absent: dead from step 0 (no obs, no state, no reward);
  2. absent team slots (``team_absent``: how many, uniform; which, uniform): fewer robots
     deployed, each absent one dead from step 0 (no-op only, zero obs), as the dead are;
  3. the layout (``layouts``: probabilities): *reflect* (the team at random points on one side of
     the centre line, the opponents at the mirrored points; extra units of the larger side drawn
     on their own side) or *surrounded* (the team near the world centre, the opponents in 1-3
     groups on a ring round it);
  4. the orientation: the layout turned by a uniform random angle about the world centre;
  5. the opponents' stance (``opponents.hold``: probability): hold position (fire at agents in
     reach, never move: the team has to find them) or attack-move toward the team.
Every start position is legal: inside the walls, clear of every obstacle and of every other unit
(by ``clearance``); a point that is not is redrawn.

Body indices, unit types per body, the engage actions and the obs / state layouts stay fixed (the
pool's size), so the batched kernels (``combat_batch``) run these scenarios unchanged: the only
per-episode constants are the opponents present and the reward scale (the episode's maximum
raw reward is that of its own opponents).
"""

from __future__ import annotations

import math

import numpy as np

from sim.config import ConfigError
from sim.scenarios.combat import CombatEnv
from sim.scenarios.schema import OpponentDraw, ProceduralConfig

_TRIES = 200  # draws of one point before the whole layout is redrawn
_RESTARTS = 50


def draw_composition(
    rng: np.random.Generator, draw: OpponentDraw, caps: dict[str, int]
) -> list[str]:
    """Unit types of this episode's opponents, in draw order: a count uniform in ``draw.count``,
    then each type by ``draw.types``; a draw with more of a type than ``caps`` allows is redrawn."""
    names = list(draw.types)
    p = np.array([draw.types[n] for n in names], dtype=np.float64)
    p = p / p.sum()
    cum = np.cumsum(p)
    cap = [caps.get(n, 0) for n in names]
    lo, hi = draw.count
    last = len(names) - 1
    for _ in range(1000):
        n = int(rng.integers(lo, hi + 1))
        k = [min(int(i), last) for i in np.searchsorted(cum, rng.random(n), side="right")]
        if all(k.count(i) <= c for i, c in enumerate(cap)):
            return [names[i] for i in k]
    raise ConfigError(f"procedural.opponents: no draw fits the pool {caps} (count {[lo, hi]})")


def composition_probabilities(draw: OpponentDraw, caps: dict[str, int]) -> dict[tuple, float]:
    """Exact probability of each (count, per-type counts) outcome of :func:`draw_composition`
    (for tests: the redraw conditions on the caps)."""
    names = list(draw.types)
    p = np.array([draw.types[n] for n in names], dtype=np.float64)
    p = p / p.sum()
    lo, hi = draw.count
    out: dict[tuple, float] = {}

    def splits(n: int, m: int):
        if m == 1:
            yield (n,)
            return
        for a in range(n + 1):
            for rest in splits(n - a, m - 1):
                yield (a, *rest)

    for n in range(lo, hi + 1):
        for ks in splits(n, len(names)):
            if any(k > caps.get(t, 0) for k, t in zip(ks, names)):
                continue
            ways = math.factorial(n) / math.prod(math.factorial(k) for k in ks)
            out[(n, ks)] = ways * float(np.prod(p ** np.array(ks))) / (hi - lo + 1)
    total = sum(out.values())
    return {k: v / total for k, v in out.items()}


class LayoutSampler:
    """Start positions of a combat episode (see the module docstring) in a given world. Plain
    Python floats: a layout is a few dozen point tests, where numpy's per-call cost dominates."""

    def __init__(self, cfg: ProceduralConfig, arena, clearance: float) -> None:
        self.cfg = cfg
        self.clearance = clearance
        self.size = (float(arena.width), float(arena.height))
        self.boxes = [tuple(b) for b in arena.boxes.tolist()]
        self.centre = (self.size[0] / 2.0, self.size[1] / 2.0)
        names = list(cfg.layouts)
        w = np.array([cfg.layouts[n] for n in names], dtype=np.float64)
        self.names, self.cum = names, np.cumsum(w / w.sum())

    def legal(self, p: tuple, r: float, placed: list, radii: list) -> bool:
        """``p`` = (x, y) is inside the walls and clear of the obstacles and the placed units
        (the tests of ``Arena.points_free``, with the clearance added)."""
        x, y = p
        m = r + self.clearance
        if not (m <= x <= self.size[0] - m and m <= y <= self.size[1] - m):
            return False
        for x0, y0, x1, y1 in self.boxes:
            if x0 - m < x < x1 + m and y0 - m < y < y1 + m:
                return False
        c = self.clearance
        return all(math.hypot(x - q[0], y - q[1]) >= r + rq + c for q, rq in zip(placed, radii))

    def draw(
        self, rng: np.random.Generator, team_r: list, opp_r: list
    ) -> tuple[np.ndarray, np.ndarray, str]:
        """(team positions (A, 2), opponent positions (n, 2), layout name)."""
        k = min(int(np.searchsorted(self.cum, rng.random(), side="right")), len(self.names) - 1)
        layout = self.names[k]
        theta = float(rng.uniform(0.0, 2.0 * math.pi)) if self.cfg.rotate else 0.0
        cs, sn = math.cos(theta), math.sin(theta)
        cx, cy = self.centre

        def to_world(u: float, v: float) -> tuple[float, float]:
            return cx + cs * u - sn * v, cy + sn * u + cs * v

        fn = self._reflect if layout == "reflect" else self._surrounded
        for _ in range(_RESTARTS):
            out = fn(rng, team_r, opp_r, to_world)
            if out is not None:
                team, opp = out
                return np.array(team).reshape(-1, 2), np.array(opp).reshape(-1, 2), layout
        raise ConfigError(
            f"procedural: cannot place a legal '{layout}' layout (world too small or too "
            "crowded for the units?)"
        )

    def _reflect(self, rng, team_r, opp_r, to_world):
        cf = self.cfg.reflect
        A, n = len(team_r), len(opp_r)
        team: list = []
        opp: list = []
        placed: list = []
        radii: list = []
        x0, x1, ymax = cf.x[0], cf.x[1], cf.y
        for k in range(max(A, n)):
            for _ in range(_TRIES):
                u = rng.uniform(x0, x1)
                v = rng.uniform(-ymax, ymax)
                pt, po = to_world(-u, v), to_world(u, v)
                ok = k >= A or self.legal(pt, team_r[k], placed, radii)
                if ok and k < n:
                    if k < A:
                        ok = self.legal(po, opp_r[k], placed + [pt], radii + [team_r[k]])
                    else:
                        ok = self.legal(po, opp_r[k], placed, radii)
                if ok:
                    break
            else:
                return None
            if k < A:
                team.append(pt)
                placed.append(pt)
                radii.append(team_r[k])
            if k < n:
                opp.append(po)
                placed.append(po)
                radii.append(opp_r[k])
        return team, opp

    def _surrounded(self, rng, team_r, opp_r, to_world):
        cf = self.cfg.surrounded
        A, n = len(team_r), len(opp_r)
        placed: list = []
        radii: list = []
        two_pi = 2.0 * math.pi

        def disc(cu: float, cv: float, radius: float, r: float) -> tuple | None:
            for _ in range(_TRIES):
                rad = radius * math.sqrt(rng.random())
                ang = rng.uniform(0.0, two_pi)
                p = to_world(cu + rad * math.cos(ang), cv + rad * math.sin(ang))
                if self.legal(p, r, placed, radii):
                    placed.append(p)
                    radii.append(r)
                    return p
            return None

        team = [disc(0.0, 0.0, cf.centre_radius, team_r[i]) for i in range(A)]
        if None in team:
            return None
        g = int(rng.integers(cf.groups[0], min(cf.groups[1], n) + 1))
        phi0 = rng.uniform(0.0, two_pi)
        step = two_pi / g
        centres = []
        for k in range(g):
            a = phi0 + k * step + rng.uniform(-0.25, 0.25) * step
            d = rng.uniform(cf.ring[0], cf.ring[1])
            centres.append((d * math.cos(a), d * math.sin(a)))
        opp = []
        for k in range(n):
            p = disc(*centres[k % g], cf.group_radius, opp_r[k])
            if p is None:
                return None
            opp.append(p)
        return team, opp


class ProceduralCombat(CombatEnv):
    """A combat scenario whose every episode is drawn from its seed (the module docstring)."""

    procedural_keys = frozenset(
        ("layouts", "rotate", "reflect", "surrounded", "opponents", "team_absent", "clearance")
    )

    def _precompute(self) -> None:
        super()._precompute()
        pr = self.config.procedural
        if pr is None:
            raise ConfigError(f"{self.name} needs a 'procedural' section")
        self.procedural: ProceduralConfig = pr
        A = self.n_agents
        if pr.team_absent[1] >= A:
            raise ConfigError(
                f"procedural.team_absent: at most {A - 1} of {A} team slots may be absent"
            )
        types = self.units.type_names[A:]
        self._pool = {
            t: [A + k for k, x in enumerate(types) if x == t] for t in dict.fromkeys(types)
        }
        self._caps = {t: len(v) for t, v in self._pool.items()}
        ut = self.config.unit_types
        self._type_radius = {t: ut[t].radius for t in self._pool}
        self._type_health = {t: ut[t].health for t in self._pool}
        self._sampler = LayoutSampler(pr, self.arena, pr.clearance)
        self._team_radius = self.units.radius[:A].tolist()
        self.layout = ""
        """this episode's layout name ('reflect' / 'surrounded')"""

    def _draw_opponents(self) -> list[str]:
        pr = self.procedural
        if pr.opponents is None:
            return list(self.units.type_names[self.n_agents :])
        return draw_composition(self.rng, pr.opponents, self._caps)

    def _spawn(self) -> None:
        A, N, rw = self.n_agents, self.n_bodies, self.config.reward
        comp = self._draw_opponents()
        lo, hi = self.procedural.team_absent
        n_absent = int(self.rng.integers(lo, hi + 1))
        absent = np.sort(self.rng.choice(A, size=n_absent, replace=False)) if n_absent else []
        opp_r = [self._type_radius[t] for t in comp]
        team_pos, opp_pos, self.layout = self._sampler.draw(self.rng, self._team_radius, opp_r)
        od = self.procedural.opponents
        hold = od is not None and od.hold > 0.0 and bool(self.rng.random() < od.hold)
        pos = np.empty((N, 2))
        pos[:A] = team_pos
        pos[A:] = opp_pos[0]  # absent pool bodies: parked (they collide with nothing)
        present = np.zeros(N, dtype=bool)
        present[:A] = True
        present[absent] = False
        used = {t: 0 for t in self._pool}
        for t, p in zip(comp, opp_pos):
            b = self._pool[t][used[t]]
            used[t] += 1
            pos[b] = p
            present[b] = True
        self._place_bodies(pos)
        gone = np.flatnonzero(~present)
        if len(gone):
            self.hp[gone] = 0.0
            self._alive[gone] = False
            for i in gone.tolist():
                self.arena.set_enabled(i, False)
        self.battery = np.ones(A)
        self.opponents.reset()
        self.opponents.hold = hold
        self._pair_alive = None
        self._n_enemies = n = len(comp)
        self._n_alive = (A - n_absent, n)
        raw = sum(self._type_health[t] for t in comp) + rw.kill_bonus * n + rw.win_bonus
        self._reward_scale = rw.max_reward / raw
        if self.sense_on_spawn:
            self._refresh()


class ProceduralMelee(ProceduralCombat):
    """Heterogeneous UGV/UAV combat, drawn per episode (melee UGVs + ranged UAVs both sides)."""

    name = "procedural_melee"


class ProceduralLongRange(ProceduralCombat):
    """Homogeneous ranged UGVs, drawn per episode (layout, opponent count and stance)."""

    name = "procedural_long_range"

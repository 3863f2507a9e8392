"""The physical world: a walled 2-D pymunk space with box obstacles and circular robots.

Robots are dynamic circles with infinite moment (no spin). Each env step the controller writes
all velocities at once and reads all positions back with ``pymunk.batch`` (one C call each way),
then the space is stepped ``substeps`` times. Line of sight is pure numpy (slab test of every
segment against every obstacle box), so sensing for all pairs costs a handful of array ops.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pymunk
import pymunk.batch as pb

from sim import robots

try:  # the cffi handles pymunk.batch itself calls through
    from pymunk._chipmunk_cffi import ffi as _ffi
    from pymunk._chipmunk_cffi import lib as _lib
except ImportError:  # pragma: no cover - other pymunk layouts: public API only
    _ffi = _lib = None

_WALL_RADIUS = 1.0


class Arena:
    """Physics for ``n`` robots in a ``width`` x ``height`` world.

    ``obstacles``: sequence of boxes ``(x, y, w, h)`` (lower-left corner, size), in metres.
    """

    def __init__(
        self,
        width: float,
        height: float,
        obstacles: Sequence[Sequence[float]],
        kinds: np.ndarray,
        radii: np.ndarray,
        substeps: int = 2,
    ) -> None:
        self.width, self.height = float(width), float(height)
        self.substeps = int(substeps)
        self.boxes = np.array(
            [(x, y, x + w, y + h) for x, y, w, h in obstacles], dtype=np.float64
        ).reshape(-1, 4)  # (B, 4): xmin, ymin, xmax, ymax
        self.kinds = np.asarray(kinds, dtype=np.int64)
        self.radii = np.asarray(radii, dtype=np.float64)
        self.n = len(self.kinds)

        space = pymunk.Space()
        space.iterations = 4
        # commanded velocities are re-imposed every step: resolve overlaps almost fully per
        # (long) sub-step so robots do not sink into walls and obstacles
        space.collision_bias = 1e-6
        space.collision_slop = 0.01
        static = space.static_body
        r = _WALL_RADIUS
        w, h = self.width, self.height
        for a, b in (
            ((-r, -r), (w + r, -r)),
            ((w + r, -r), (w + r, h + r)),
            ((w + r, h + r), (-r, h + r)),
            ((-r, h + r), (-r, -r)),
        ):
            seg = pymunk.Segment(static, a, b, r)
            seg.filter = robots.STATIC_WALL_FILTER
            seg.friction = 0.0
            space.add(seg)
        for x0, y0, x1, y1 in self.boxes:
            poly = pymunk.Poly(static, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
            poly.filter = robots.STATIC_OBSTACLE_FILTER
            poly.friction = 0.0
            space.add(poly)
        self.bodies: list[pymunk.Body] = []
        self.shapes: list[pymunk.Circle] = []
        for kind, rad in zip(self.kinds, self.radii):
            body = pymunk.Body(1.0, float("inf"))
            shape = pymunk.Circle(body, float(rad))
            shape.friction = 0.0
            shape.elasticity = 0.0
            shape.filter = robots.KIND_FILTERS[kind]
            space.add(body, shape)
            self.bodies.append(body)
            self.shapes.append(shape)
        self.space = space

        # pymunk.batch reads/writes every body of the space (the static body included) in native
        # iteration order: map that order to our robot indices once.
        buf = pb.Buffer()
        pb.get_space_bodies(space, pb.BodyFields.BODY_ID, buf)
        native_ids = np.frombuffer(buf.int_buf(), dtype=np.int64)
        index_of = {b.id: i for i, b in enumerate(self.bodies)}
        rec = np.array([index_of.get(int(x), -1) for x in native_ids], dtype=np.int64)
        self._rec_robot = np.nonzero(rec >= 0)[0]  # record slots that hold robots
        self._rec_index = rec[self._rec_robot]  # ... and which robot each holds
        self._n_rec = len(rec)
        self._prefix = bool(
            np.all(self._rec_robot == np.arange(self.n))
            and np.all(self._rec_index == np.arange(self.n))
        )
        self._vel_buf = pb.Buffer()
        self._pos_buf = pb.Buffer()
        self._vel_native = np.zeros((self._n_rec, 2), dtype=np.float64)
        self._vel_flat = self._vel_native.reshape(-1)  # a view
        self._vel_buf.set_float_buf(self._vel_native)  # bound once; written in place
        self._enabled = [True] * self.n  # a list: per-body reads on the hot path
        self._fast = False
        self._init_fast_path()

    def _init_fast_path(self) -> None:
        """The env step calls the same C functions as ``pb.set_space_bodies``,
        ``pb.get_space_bodies`` and ``Space.step``, minus their per-call Python wrapping (a new
        cffi struct per batch call, the deferred add/remove bookkeeping of ``Space.step``, which
        this arena never uses since bodies are only added in ``__init__``): ~10 us of a ~15 us
        physics step for 10 bodies. Falls back to the public calls if pymunk's internals differ."""
        try:
            space = self.space
            cp_space = space._space
            if space.threaded or not hasattr(space, "_bodies_to_check"):
                return
            set_data = _ffi.new("pmBatchedData *")
            set_data.fields = pb.BodyFields.VELOCITY.value
            set_data.floatArray = self._vel_buf._float_arr
            set_data.intArray = self._vel_buf._int_arr
            get_data = _ffi.new("pmBatchedData *")
            get_data.fields = pb.BodyFields.POSITION.value
            get_data.floatArray = self._pos_buf._float_arr
            get_data.intArray = self._pos_buf._int_arr
            set_it = _ffi.addressof(_lib, "pmSpaceBodySetIteratorFuncBatched")
            get_it = _ffi.addressof(_lib, "pmSpaceBodyGetIteratorFuncBatched")
            step_fn, each_fn = _lib.cpSpaceStep, _lib.cpSpaceEachBody
        except Exception:  # pragma: no cover
            return
        self._cp_space, self._cp_step, self._cp_each = cp_space, step_fn, each_fn
        self._set_data, self._get_data, self._set_it, self._get_it = (
            set_data,
            get_data,
            set_it,
            get_it,
        )
        self._pos_farr = self._pos_buf._float_arr
        self._pos_ptr = None
        self._pos_view = None
        self._fast = True

    # ------------------------------------------------------------------ bodies
    def set_positions(self, pos: np.ndarray) -> None:
        """Teleport every robot (n, 2) and zero its velocity."""
        if _lib is not None:  # Body.position / .velocity's own C calls, minus their hooks
            set_pos, set_vel = _lib.cpBodySetPosition, _lib.cpBodySetVelocity
            for body, xy in zip(self.bodies, np.asarray(pos, dtype=np.float64).tolist()):
                set_pos(body._body, xy)
                set_vel(body._body, (0.0, 0.0))
            return
        for body, (x, y) in zip(self.bodies, pos):  # pragma: no cover
            body.position = (float(x), float(y))
            body.velocity = (0.0, 0.0)

    def set_enabled(self, i: int, enabled: bool) -> None:
        """A disabled (dead) robot keeps its body but collides with nothing and stays put."""
        if self._enabled[i] != enabled:
            self._enabled[i] = enabled
            f = robots.KIND_FILTERS[self.kinds[i]] if enabled else robots.DEAD_FILTER
            if _lib is not None:  # Shape.filter's own C call, minus its attribute hooks
                _lib.cpShapeSetFilter(self.shapes[i]._shape, f)
            else:  # pragma: no cover
                self.shapes[i].filter = f

    def enable_all(self) -> None:
        """Every robot enabled again (an episode start): only the disabled ones are touched."""
        for i in [i for i, on in enumerate(self._enabled) if not on]:
            self.set_enabled(i, True)

    def step(self, vel: np.ndarray, dt: float) -> np.ndarray:
        """Command velocities (n, 2) m/s (an array or n (vx, vy) pairs) for ``dt`` seconds;
        return the new positions (n, 2)."""
        if self._prefix:
            if type(vel) is list:  # (vx, vy) pairs: numpy parses a flat list ~2x faster
                self._vel_flat[: 2 * self.n] = [c for v in vel for c in v]
            else:
                self._vel_native[: self.n] = vel
        else:
            self._vel_native[self._rec_robot] = np.asarray(vel, dtype=np.float64)[self._rec_index]
        sub = dt / self.substeps
        if not self._fast or self.space._bodies_to_check:
            pb.set_space_bodies(self.space, pb.BodyFields.VELOCITY, self._vel_buf)
            for _ in range(self.substeps):
                self.space.step(sub)
            return self.positions()
        self._vel_buf._float_arr.num = 0  # what set_space_bodies does around its C call
        self._cp_each(self._cp_space, self._set_it, self._set_data)
        step, cp_space = self._cp_step, self._cp_space
        for _ in range(self.substeps):
            step(cp_space, sub)
        return self.positions()

    def positions(self) -> np.ndarray:
        """Robot positions (n, 2), one batch read."""
        buf = self._pos_buf
        if self._fast:
            fa = self._pos_farr
            fa.num = 0  # Buffer.clear() + get_space_bodies
            self._cp_each(self._cp_space, self._get_it, self._get_data)
            if fa.arr != self._pos_ptr:  # (re)allocated by the C side: new view
                self._pos_ptr = fa.arr
                self._pos_view = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(
                    self._n_rec, 2
                )
            p = self._pos_view
        else:
            buf.clear()
            pb.get_space_bodies(self.space, pb.BodyFields.POSITION, buf)
            p = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(self._n_rec, 2)
        if self._prefix:
            return p[: self.n].copy()
        out = np.empty((self.n, 2))
        out[self._rec_index] = p[self._rec_robot]
        return out

    # ------------------------------------------------------------------ many arenas
    def bind_batch(self, vel_row: np.ndarray, pos_row: np.ndarray) -> tuple | None:
        """Point this arena's velocity and position buffers at rows of a batch's arrays
        (float64, ``2 * n_records + 2`` long: one spare pair so the C side never grows them), for
        :func:`step_arenas`; returns the handle it takes, or None without the fast path (then
        step the arena with :meth:`step`)."""
        if not self._fast:
            return None
        need = 2 * self._n_rec + 2
        if vel_row.shape != (need,) or pos_row.shape != (need,):
            raise ValueError(f"bind_batch: rows of {need} float64 expected")
        self._vel_native = vel_row[: 2 * self._n_rec].reshape(self._n_rec, 2)
        self._vel_flat = vel_row
        self._vel_buf.set_float_buf(vel_row)
        self._pos_buf.set_float_buf(pos_row)
        self._pos_ptr = None
        return (
            self._cp_space,
            self._vel_buf._float_arr,
            self._pos_farr,
            self._set_data,
            self._get_data,
        )

    def record_slots(self) -> tuple[np.ndarray, np.ndarray, bool]:
        """(record slots holding robots, the robot in each, whether records 0..n-1 are robots
        0..n-1): how to read robot rows out of a batch's position records."""
        return self._rec_robot, self._rec_index, self._prefix

    # ------------------------------------------------------------------ geometry
    def segments_clear(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """True where segment p->q (broadcastable (..., 2) arrays) crosses no obstacle box."""
        if len(self.boxes) == 0:
            return np.ones(np.broadcast_shapes(p.shape, q.shape)[:-1], dtype=bool)
        d = q - p
        d = np.where(np.abs(d) < 1e-9, 1e-9, d)
        inv = 1.0 / d
        px = p[..., 0:1]
        py = p[..., 1:2]
        b = self.boxes
        tx1 = (b[:, 0] - px) * inv[..., 0:1]
        tx2 = (b[:, 2] - px) * inv[..., 0:1]
        ty1 = (b[:, 1] - py) * inv[..., 1:2]
        ty2 = (b[:, 3] - py) * inv[..., 1:2]
        tmin = np.maximum(np.minimum(tx1, tx2), np.minimum(ty1, ty2))
        tmax = np.minimum(np.maximum(tx1, tx2), np.maximum(ty1, ty2))
        hit = (tmax >= np.maximum(tmin, 0.0)) & (tmin <= 1.0)
        return ~hit.any(axis=-1)

    def points_free(self, pts: np.ndarray, margin: np.ndarray | float) -> np.ndarray:
        """True where points (..., 2) are inside the walls and outside every obstacle (inflated by
        ``margin``, broadcastable to pts[..., 0])."""
        x, y = pts[..., 0], pts[..., 1]
        inside = (
            (x >= margin) & (x <= self.width - margin) & (y >= margin) & (y <= self.height - margin)
        )
        if len(self.boxes) == 0:
            return inside
        m = np.asarray(margin)[..., None] if np.ndim(margin) else margin
        b = self.boxes
        inb = (
            (x[..., None] > b[:, 0] - m)
            & (x[..., None] < b[:, 2] + m)
            & (y[..., None] > b[:, 1] - m)
            & (y[..., None] < b[:, 3] + m)
        )
        return inside & ~inb.any(axis=-1)

    # ------------------------------------------------------------------ occupancy grids
    # Point queries in the env's hot loop go through precomputed boolean grids (one fancy-index
    # lookup for any number of points) instead of testing every box each time.
    CELL = 0.1
    PAD = 4.0

    def occupancy_grid(self, margin: float, obstacles: bool = True) -> np.ndarray:
        """bool (nx, ny): True where a circle of radius ``margin`` centred on the cell centre is
        inside the walls and (if ``obstacles``) clear of every box inflated by ``margin``."""
        c, pad = self.CELL, self.PAD
        xs = (np.arange(int(np.ceil((self.width + 2 * pad) / c))) + 0.5) * c - pad
        ys = (np.arange(int(np.ceil((self.height + 2 * pad) / c))) + 0.5) * c - pad
        # every test is per axis (cell (i, j) is at (xs[i], ys[j])): outer products of 1-D masks
        fx = (xs >= margin) & (xs <= self.width - margin)
        fy = (ys >= margin) & (ys <= self.height - margin)
        free = fx[:, None] & fy[None, :]
        if obstacles:
            for x0, y0, x1, y1 in self.boxes:
                bx = np.flatnonzero((xs > x0 - margin) & (xs < x1 + margin))
                by = np.flatnonzero((ys > y0 - margin) & (ys < y1 + margin))
                free[np.ix_(bx, by)] = False
        return free

    def cells(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Grid indices (ix, iy) of points (..., 2); points must lie within PAD of the world
        (robots stay inside the walls and only probe a step ahead)."""
        k = ((pts + self.PAD) * (1.0 / self.CELL)).astype(np.intp)
        return k[..., 0], k[..., 1]

    def raw_step(self, dt: float) -> None:
        """Space stepping only (the benchmark floor)."""
        sub = dt / self.substeps
        for _ in range(self.substeps):
            self.space.step(sub)


def step_arenas(handles: Sequence[tuple], substeps: int, dt: float) -> None:
    """Step arenas bound with :meth:`Arena.bind_batch`: write each one's velocities from its
    velocity row, step its space ``substeps`` times over ``dt`` and read its positions into its
    position row; the same C calls as :meth:`Arena.step`, with no per-arena numpy or Python
    wrapping."""
    if not handles:
        return
    each, step = _lib.cpSpaceEachBody, _lib.cpSpaceStep
    set_it = _ffi.addressof(_lib, "pmSpaceBodySetIteratorFuncBatched")
    get_it = _ffi.addressof(_lib, "pmSpaceBodyGetIteratorFuncBatched")
    sub = dt / substeps
    for cp_space, vel_arr, pos_arr, set_data, get_data in handles:
        vel_arr.num = 0
        each(cp_space, set_it, set_data)
        for _ in range(substeps):
            step(cp_space, sub)
        pos_arr.num = 0
        each(cp_space, get_it, get_data)


class ArenaBatch:
    """E arenas of one scenario stepped as one (the batched combat rules' physics).

    One velocity row and one position row per arena in two [E, 2 * records + 2] arrays, bound to
    each arena (:meth:`Arena.bind_batch`): a step writes all velocities and reads all positions
    in one numpy op each, and the C calls run in one loop (:func:`step_arenas`); arenas without
    the fast path (or with differing body records) are stepped one by one."""

    def __init__(self, arenas: Sequence[Arena], dt: float) -> None:
        self.arenas = list(arenas)
        self.E = E = len(self.arenas)
        self.N = self.arenas[0].n
        self.dt = dt
        slots = self.arenas[0].record_slots()
        same = all(
            all(
                np.array_equal(x, y) if isinstance(x, np.ndarray) else x == y
                for x, y in zip(a.record_slots(), slots)
            )
            for a in self.arenas
        )
        self._handles = None
        if not same or not all(a._fast for a in self.arenas):
            return
        n_rec = self.arenas[0]._n_rec
        self._vel_rec = np.zeros((E, 2 * n_rec + 2))
        self._pos_rec = np.zeros((E, 2 * n_rec + 2))
        self._handles = [
            a.bind_batch(self._vel_rec[e], self._pos_rec[e]) for e, a in enumerate(self.arenas)
        ]
        self._rec_robot, self._rec_index, self._prefix = slots
        self._n_rec = n_rec
        self._substeps = self.arenas[0].substeps

    def step(self, rows: np.ndarray, vel: np.ndarray) -> np.ndarray:
        """Command velocities [M, N, 2] to the arenas of ``rows`` for one env step; returns their
        new positions [M, N, 2]."""
        if self._handles is None:
            return np.stack(
                [self.arenas[e].step(vel[k], self.dt) for k, e in enumerate(rows.tolist())]
            )
        M, N, n2 = len(rows), self.N, 2 * self._n_rec
        full = M == self.E
        if self._prefix:
            if full:
                self._vel_rec[:, : 2 * N] = vel.reshape(M, 2 * N)
            else:
                self._vel_rec[rows, : 2 * N] = vel.reshape(M, 2 * N)
        else:
            V = self._vel_rec[:, :n2].reshape(self.E, self._n_rec, 2)
            V[rows[:, None], self._rec_robot] = vel[:, self._rec_index]
        h = self._handles
        step_arenas(h if full else [h[e] for e in rows.tolist()], self._substeps, self.dt)
        P = self._pos_rec if full else self._pos_rec[rows]
        if self._prefix:
            return P[:, : 2 * N].reshape(M, N, 2).copy()
        out = np.empty((M, N, 2))
        out[:, self._rec_index] = P[:, :n2].reshape(M, self._n_rec, 2)[:, self._rec_robot]
        return out

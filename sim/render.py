"""Fast numpy rasteriser for arena frames, plus GIF / PNG writers (Pillow, via matplotlib's dep).

Colours: team blue, opponents red, UAVs lighter with a dark ring (drawn above obstacles), dead
robots small grey dots, obstacles dark grey, mission targets yellow (unknown: hollow, known:
filled, rescued: green), the charging station a cyan ring.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np

from sim import robots

if TYPE_CHECKING:
    from sim.scenarios.base import ArenaEnv

_BG = np.array([245, 245, 240], np.uint8)
_OBST = np.array([90, 90, 90], np.uint8)
_WALL = np.array([40, 40, 40], np.uint8)
_TEAM = {robots.UGV: np.array([30, 90, 200], np.uint8), robots.UAV: np.array([110, 170, 255], np.uint8)}
_OPP = {robots.UGV: np.array([200, 40, 40], np.uint8), robots.UAV: np.array([255, 130, 110], np.uint8)}
_DEAD = np.array([170, 170, 170], np.uint8)


def _disc(img: np.ndarray, cx: float, cy: float, r: float, colour: np.ndarray, ring: float = 0.0) -> None:
    h, w, _ = img.shape
    x0, x1 = max(int(cx - r - 1), 0), min(int(cx + r + 2), w)
    y0, y1 = max(int(cy - r - 1), 0), min(int(cy + r + 2), h)
    if x0 >= x1 or y0 >= y1:
        return
    yy, xx = np.mgrid[y0:y1, x0:x1]
    d2 = (xx + 0.5 - cx) ** 2 + (yy + 0.5 - cy) ** 2
    mask = d2 <= r * r
    if ring > 0:
        mask &= d2 >= (r - ring) ** 2
    img[y0:y1, x0:x1][mask] = colour


def render_env(env: ArenaEnv, size: int = 384) -> np.ndarray:
    """RGB uint8 (size, size*W/H, 3) picture of the env's current state (y up), drawn from
    ``env.snapshot()`` (and, in the mission, the station of ``env.mission``)."""
    s = env.snapshot()
    width, height = s.size
    scale = size / max(width, height)
    W, H = int(round(width * scale)), int(round(height * scale))
    img = np.empty((H + 4, W + 4, 3), np.uint8)
    img[:] = _WALL
    img[2:-2, 2:-2] = _BG
    view = img[2:-2, 2:-2]

    def px(x: float, y: float) -> tuple[float, float]:
        return x * scale, (height - y) * scale

    for x0, y0, x1, y1 in s.boxes:
        c0, r0 = px(x0, y1)
        c1, r1 = px(x1, y0)
        view[max(int(r0), 0):int(np.ceil(r1)), max(int(c0), 0):int(np.ceil(c1))] = _OBST
    mission = getattr(env, "mission", None) is not None
    if mission:
        m = env.mission
        sx, sy = px(*m.station)
        _disc(view, sx, sy, m.station_radius * scale, np.array([0, 170, 190], np.uint8), ring=2.0)
        for j, (tx, ty) in enumerate(s.targets):
            cx, cy = px(tx, ty)
            if s.target_rescued[j]:
                _disc(view, cx, cy, 0.6 * scale, np.array([40, 170, 60], np.uint8))
            elif s.target_known[j]:
                _disc(view, cx, cy, 0.6 * scale, np.array([235, 190, 20], np.uint8))
            else:
                _disc(view, cx, cy, 0.6 * scale, np.array([235, 190, 20], np.uint8), ring=1.5)
    A = s.n_agents
    kinds = s.kind
    order = np.argsort(kinds, kind="stable")          # ground first, aerial drawn on top
    for i in order:
        cx, cy = px(*s.pos[i])
        r = s.radius[i] * scale
        if not s.alive[i]:
            _disc(view, cx, cy, max(r * 0.4, 1.0), _DEAD)
            continue
        col = (_TEAM if i < A else _OPP)[int(kinds[i])]
        _disc(view, cx, cy, r, col)
        if kinds[i] == robots.UAV:
            _disc(view, cx, cy, r, np.array([20, 20, 20], np.uint8), ring=1.0)
        hp = s.health[i] / s.max_health[i] if not mission else s.battery[i]
        # health (mission: battery) bar above the robot
        bw = int(max(2 * r, 4))
        bx, by = int(cx - bw / 2), int(cy - r - 4)
        if 0 <= by < view.shape[0]:
            xa, xb = max(bx, 0), min(bx + bw, view.shape[1])
            view[by:by + 2, xa:xb] = (60, 60, 60)
            xf = min(bx + int(round(bw * float(hp))), view.shape[1])
            view[by:by + 2, xa:max(xf, xa)] = (40, 200, 60)
    return img


def save_png(frame: np.ndarray, path: str | Path) -> None:
    """Write an RGB frame as a PNG."""
    from PIL import Image
    Image.fromarray(np.asarray(frame, np.uint8)).save(str(path))


def save_gif(frames: Sequence[np.ndarray], path: str | Path, fps: int = 8) -> None:
    """Write RGB frames as a looping GIF at ``fps`` frames per second."""
    from PIL import Image
    if not frames:
        raise ValueError("save_gif: no frames")
    ims = [Image.fromarray(np.asarray(f, np.uint8)) for f in frames]
    ims[0].save(str(path), save_all=True, append_images=ims[1:], duration=int(1000 / fps), loop=0)

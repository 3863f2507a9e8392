"""Fast numpy rasteriser for arena frames, plus GIF / PNG writers (Pillow, via matplotlib's dep).

Colours: team blue, opponents red, UAVs lighter with a dark ring (drawn above obstacles), dead
robots small grey dots, obstacles dark grey, mission targets (unknown: a khaki ring, known: a
yellow disc, rescued: green), the charging station a cyan ring. With ``needs`` (each team robot's needs
weights), a bar chart under every live robot (one bar per need category, height = weight, colours
:data:`NEED_COLOURS`) and a legend band below the arena naming the categories (and, in the
mission, the target and station symbols). ``ivrl_ros.nodes.world`` draws the same in RViz markers.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sim import robots

if TYPE_CHECKING:
    from sim.scenarios.base import ArenaEnv

_BG = np.array([245, 245, 240], np.uint8)
_OBST = np.array([90, 90, 90], np.uint8)
_WALL = np.array([40, 40, 40], np.uint8)
_TEAM = {
    robots.UGV: np.array([30, 90, 200], np.uint8),
    robots.UAV: np.array([110, 170, 255], np.uint8),
}
_OPP = {
    robots.UGV: np.array([200, 40, 40], np.uint8),
    robots.UAV: np.array([255, 130, 110], np.uint8),
}
_DEAD = np.array([170, 170, 170], np.uint8)
#: one colour per need category, in the env's ``need_names`` order (cycled beyond 6): shared with
#: the RViz markers (``ivrl_ros.nodes.world``), so a category looks the same everywhere
NEED_COLOURS = (
    (0.12, 0.47, 0.71),
    (0.17, 0.63, 0.17),
    (0.84, 0.15, 0.16),
    (0.58, 0.40, 0.74),
    (1.00, 0.50, 0.05),
    (0.55, 0.34, 0.29),
)
#: mission symbols (RGB 0..1): target unknown / discovered / rescued, charging station
TARGET_COLOURS = {
    "unknown": (0.62, 0.58, 0.45),
    "discovered": (0.92, 0.75, 0.08),
    "rescued": (0.16, 0.67, 0.24),
}
STATION_COLOUR = (0.0, 0.67, 0.75)


def need_colour(k: int) -> tuple[float, float, float]:
    """RGB (0..1) of need category ``k``."""
    return NEED_COLOURS[k % len(NEED_COLOURS)]


def _rgb8(c: tuple[float, float, float]) -> np.ndarray:
    return np.array([round(255 * x) for x in c], np.uint8)


def _disc(
    img: np.ndarray, cx: float, cy: float, r: float, colour: np.ndarray, ring: float = 0.0
) -> None:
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


def render_env(env: ArenaEnv, size: int = 384, needs: np.ndarray | None = None) -> np.ndarray:
    """RGB uint8 (size, size*W/H, 3) picture of the env's current state (y up), drawn from
    ``env.snapshot()`` (and, in the mission, the station of ``env.mission``); with ``needs``
    ((n_agents, K) weights) the needs bar charts and a legend band below."""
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
        view[max(int(r0), 0) : int(np.ceil(r1)), max(int(c0), 0) : int(np.ceil(c1))] = _OBST
    mission = getattr(env, "mission", None) is not None
    if mission:
        m = env.mission
        sx, sy = px(*m.station)
        _disc(view, sx, sy, m.station_radius * scale, _rgb8(STATION_COLOUR), ring=2.0)
        for j, (tx, ty) in enumerate(s.targets):
            cx, cy = px(tx, ty)
            if s.target_rescued[j]:
                _disc(view, cx, cy, 0.6 * scale, _rgb8(TARGET_COLOURS["rescued"]))
            elif s.target_known[j]:
                _disc(view, cx, cy, 0.6 * scale, _rgb8(TARGET_COLOURS["discovered"]))
            else:
                _disc(view, cx, cy, 0.6 * scale, _rgb8(TARGET_COLOURS["unknown"]), ring=1.5)
    A = s.n_agents
    kinds = s.kind
    order = np.argsort(kinds, kind="stable")  # ground first, aerial drawn on top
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
            view[by : by + 2, xa:xb] = (60, 60, 60)
            xf = min(bx + int(round(bw * float(hp))), view.shape[1])
            view[by : by + 2, xa : max(xf, xa)] = (40, 200, 60)
        if needs is not None and i < A:
            _needs_bars(view, cx, cy + r + 2, np.asarray(needs[i], float))
    if needs is None:
        return img
    names = list(env.get_env_info()["need_names"])
    return _with_legend(img, names, mission)


def _needs_bars(view: np.ndarray, cx: float, top: float, w: np.ndarray, height: int = 14) -> None:
    """One bar per need category (3 px wide, ``height`` px at weight 1) hanging below ``top``."""
    bw = 3
    x = int(cx - len(w) * bw / 2)
    y0 = int(top)
    for k, wk in enumerate(w):
        h = int(round(height * min(max(float(wk), 0.0), 1.0)))
        xa, xb = max(x + k * bw, 0), min(x + (k + 1) * bw, view.shape[1])
        y1 = min(y0 + height, view.shape[0])
        if xa >= xb or y0 >= y1:
            continue
        view[y0:y1, xa:xb] = (225, 225, 220)  # the bar's full-scale slot
        view[y1 - min(h, y1 - y0) : y1, xa:xb] = _rgb8(need_colour(k))


def _with_legend(img: np.ndarray, names: list[str], mission: bool) -> np.ndarray:
    """``img`` above a legend band: the need categories' colours (and the mission's symbols)."""
    from PIL import Image, ImageDraw

    items = [(f"need {n}", need_colour(k)) for k, n in enumerate(names)]
    if mission:
        items += [
            ("target unknown (ring)", TARGET_COLOURS["unknown"]),
            ("target discovered", TARGET_COLOURS["discovered"]),
            ("target rescued", TARGET_COLOURS["rescued"]),
            ("charging station (ring)", STATION_COLOUR),
        ]
    per_row = 3
    rows = (len(items) + per_row - 1) // per_row
    band = Image.new("RGB", (img.shape[1], 14 * rows + 4), tuple(int(v) for v in _BG))
    draw = ImageDraw.Draw(band)
    col_w = img.shape[1] // per_row
    for j, (text, colour) in enumerate(items):
        x, y = (j % per_row) * col_w + 4, (j // per_row) * 14 + 3
        draw.rectangle([x, y + 2, x + 8, y + 10], fill=tuple(int(v) for v in _rgb8(colour)))
        draw.text((x + 12, y), text, fill=(30, 30, 30))
    return np.concatenate([img, np.asarray(band, np.uint8)], 0)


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

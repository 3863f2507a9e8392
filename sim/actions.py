"""Discrete action ids shared by every scenario (docs/interfaces.md)."""

from __future__ import annotations

import numpy as np

ACTION_NOOP = 0
ACTION_STOP = 1
ACTION_NORTH = 2
ACTION_SOUTH = 3
ACTION_EAST = 4
ACTION_WEST = 5
ACTION_ENGAGE_0 = 6
N_BASIC_ACTIONS = 6

# unit vectors of actions 2..5 (north = +y)
MOVE_DIRS = np.array([[0.0, 1.0], [0.0, -1.0], [1.0, 0.0], [-1.0, 0.0]])


def move_direction(action_id: int) -> tuple[float, float] | None:
    """Unit vector (dx, dy) of a move action (2..5), None for any other action id."""
    a = int(action_id)
    if ACTION_NORTH <= a <= ACTION_WEST:
        dx, dy = MOVE_DIRS[a - ACTION_NORTH]
        return float(dx), float(dy)
    return None


def action_name(action_id: int) -> str:
    a = int(action_id)
    names = ("no-op", "stop", "north", "south", "east", "west")
    if 0 <= a < N_BASIC_ACTIONS:
        return names[a]
    return f"engage {a - ACTION_ENGAGE_0}"

"""Errors raised by the arena."""

from __future__ import annotations


class ActionError(ValueError):
    """A step was given bad actions (wrong count, unknown id, unavailable action); nothing changed."""

"""An agent node's health: its counters, the obs->action latency window and the watchdog.

The watchdog guards a robot that moves on its last ``cmd_vel`` (free-running mode): when no
fresh observation has arrived for ``obs_timeout`` seconds it trips once (the node publishes a
zero Twist, logs one line and reports ``stale`` on ``/diagnostics``) and it clears at the next
fresh observation. It is armed by the first observation after activation (a robot that was
never commanded is not moving) and disarmed by deactivation. In lockstep mode the arena holds
its world still while it waits for actions, the trainer or the other robots: a silent arena is
a paused world, not a stale robot, so there the watchdog is off.
"""

from __future__ import annotations

from typing import Any


class AgentHealth:
    """What one agent node counts and measures (reported on ``/diagnostics``)."""

    def __init__(self, obs_timeout: float, free_running: bool) -> None:
        #: watchdog timeout in seconds (0: off; always off in lockstep mode)
        self.timeout = max(0.0, float(obs_timeout)) if free_running else 0.0
        self.observations = 0  # observations accepted (fresh, repeated or final)
        self.actions = 0  # actions published
        self.rejected = 0  # observations rejected (any reason)
        self.stale_obs = 0  # of those: not newer than the last one acted on (late or replayed)
        self.policy_errors = 0  # policy outputs that could not be used (not answered)
        self.zero_twists = 0  # zero cmd_vel sent instead of acting (deactivated, stale, dead)
        self.watchdog_trips = 0
        self.last_obs: float | None = None  # monotonic time of the last fresh observation
        self.stale = False  # the watchdog has tripped and no observation came since
        self.lat_sum = self.lat_max = 0.0
        self.lat_n = 0

    def fresh(self, now: float) -> float | None:
        """A fresh observation at ``now`` (monotonic s): arms the watchdog. Returns how long
        the input was missing if the watchdog had tripped (the robot acts again), else None."""
        gap = now - self.last_obs if self.stale and self.last_obs is not None else None
        self.observations += 1
        self.last_obs, self.stale = now, False
        return gap

    def overdue(self, now: float) -> float | None:
        """The watchdog's check: the age of the last observation when it has just passed the
        timeout (the caller stops the robot once), else None."""
        if self.timeout <= 0 or self.stale or self.last_obs is None:
            return None
        age = now - self.last_obs
        if age < self.timeout:
            return None
        self.stale = True
        self.watchdog_trips += 1
        return age

    def disarm(self) -> None:
        """Deactivated: no watchdog until the next observation after activation."""
        self.last_obs, self.stale = None, False

    def acted(self, seconds: float) -> None:
        """An action published ``seconds`` after its observation arrived."""
        self.actions += 1
        self.lat_sum += seconds
        self.lat_max = max(self.lat_max, seconds)
        self.lat_n += 1

    def values(self, now: float) -> dict[str, Any]:
        """The diagnostic values; the latency window (since the last call) restarts."""
        n = self.lat_n
        out = {
            "observations": self.observations,
            "actions": self.actions,
            "latency_ms_mean": 1e3 * self.lat_sum / n if n else "n/a",
            "latency_ms_max": 1e3 * self.lat_max if n else "n/a",
            "latency_samples": n,
            "obs_age_s": now - self.last_obs if self.last_obs is not None else "n/a",
            "obs_timeout_s": self.timeout,
            "stale": self.stale,
            "watchdog_trips": self.watchdog_trips,
            "zero_twists": self.zero_twists,
            "obs_rejected": self.rejected,
            "obs_stale": self.stale_obs,
            "policy_errors": self.policy_errors,
        }
        self.lat_sum = self.lat_max = 0.0
        self.lat_n = 0
        return out

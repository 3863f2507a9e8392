"""What ``team`` checks and prepares before it starts a node: its arguments (one clear line and
exit code 2 for a typo, with a did-you-mean hint), the run's shared key, and the reason a node
gave up (the end of its log)."""

from __future__ import annotations

import argparse
import difflib
import os
import secrets
import sys
from pathlib import Path

#: exit code of a usage error (argparse's own)
USAGE = 2
KEY_NAME = "weights.key"


class ArgumentProblem(Exception):
    """A team argument that cannot work; its text is the one line printed."""


def did_you_mean(value: str, known: list[str]) -> str:
    """``" (did you mean 'x'?)"`` for the closest known name, else ``""``."""
    close = difflib.get_close_matches(value, known, n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _check_name(option: str, value: str, known: list[str]) -> None:
    if value not in known:
        raise ArgumentProblem(
            f"unknown {option} {value!r}{did_you_mean(value, known)}; known: {', '.join(known)}"
        )


def check_arguments(a: argparse.Namespace) -> None:
    """Raise :class:`ArgumentProblem` for the first argument that cannot work, before any node
    starts: unknown scenario or algorithm (or an algorithm override that is not a field),
    a negative ``--duration`` (0 means no limit) or ``--episodes``, ``--arenas`` < 1."""
    import sim
    from ivrl_ros.learning.algo_config import ALGO_DIR, algo_with_overrides
    from sim.config import ConfigError

    _check_name("--scenario", a.scenario, list(sim.SCENARIOS))
    if not Path(a.algorithm).suffix:  # a name, not a path to a file
        _check_name("--algorithm", a.algorithm, sorted(q.stem for q in ALGO_DIR.glob("*.yaml")))
    try:
        algo_with_overrides(a.algorithm, str(a.algo_overrides).split())
    except ConfigError as e:
        raise ArgumentProblem(f"--algorithm {a.algorithm} / --algo-overrides: {e}") from None
    if a.duration < 0:
        raise ArgumentProblem(
            f"--duration must be >= 0 seconds (0: no time limit), got {a.duration:g}"
        )
    if a.episodes < 0:
        raise ArgumentProblem(f"--episodes must be >= 0 (0: no limit), got {a.episodes}")
    if a.arenas < 1:
        raise ArgumentProblem(f"--arenas must be >= 1, got {a.arenas}")
    if a.max_restarts < 0:
        raise ArgumentProblem(f"--max-restarts must be >= 0, got {a.max_restarts}")


def checked_or_exit(a: argparse.Namespace) -> None:
    """:func:`check_arguments`, or print its one line and exit with code 2."""
    try:
        check_arguments(a)
    except ArgumentProblem as e:
        print(f"team: error: {e}", file=sys.stderr, flush=True)
        raise SystemExit(USAGE) from None


def run_key_file(a: argparse.Namespace, run: Path) -> str:
    """The key file every node of this bring-up gets: ``--weights-key-file``, else
    ``$IVRL_WEIGHTS_KEY_FILE``, else a fresh random key written to ``<run>/weights.key``
    (owner-only); ``""`` with ``--no-key`` (unauthenticated, as by hand without a key)."""
    from ivrl_ros.nodes.cli import KEY_ENV, key_from

    if a.no_key:
        return ""
    given = a.weights_key_file or os.environ.get(KEY_ENV, "")
    if given:
        key_from(given)  # a key file that cannot be used stops the team before any node starts
        return str(given)
    path = run / KEY_NAME
    path.unlink(missing_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(secrets.token_hex(32))
    return str(path)


def log_tail(path: Path, lines: int = 8) -> list[str]:
    """The last ``lines`` non-empty lines of a node's log (its reason for exiting, mostly)."""
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return []
    return [ln for ln in text.splitlines() if ln.strip()][-lines:]

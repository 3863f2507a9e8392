"""Shared entry-point plumbing for the nodes: declared parameters, ``--help`` without ROS, spin loop.

Each node lists its parameters once, as the :class:`Param` tuple ``PARAMS`` in its module (name,
default, description, allowed values). That tuple is the only source: it declares them (with
descriptors), prints ``--help`` before ROS starts, builds ``team``'s mirroring options
(:func:`add_param_option`) and renders the tables in docs/topics.md (:func:`param_table`); tests
hold the params YAML files under config/nodes to it.
"""

from __future__ import annotations

import argparse
import signal
import sys
import textwrap
import threading
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NoReturn

ROS_ARGS = "--ros-args"

#: set by SIGINT / SIGTERM; every spin loop checks it, so a signal never interrupts a callback
STOP = threading.Event()


def _on_signal(signum, frame) -> None:
    if STOP.is_set():  # a second Ctrl-C: leave now
        raise KeyboardInterrupt
    STOP.set()


def install_stop_signals() -> None:
    """SIGINT / SIGTERM set :data:`STOP` (a second SIGINT raises KeyboardInterrupt)."""
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)


def running() -> bool:
    """rclpy is up and no SIGINT / SIGTERM arrived: spin loops go on while this holds."""
    import rclpy

    return rclpy.ok() and not STOP.is_set()


@dataclass(frozen=True)
class Param:
    """One declared node parameter; its type is the default's type."""

    name: str
    default: Any
    help: str
    choices: tuple | None = None  # allowed values (checked at start-up), None: any

    @property
    def flag(self) -> str:
        """The command-line option that mirrors it, e.g. ``--step-timeout``."""
        return "--" + self.name.replace("_", "-")


def param_table(params: Sequence[Param]) -> str:
    """The markdown table of ``params`` that docs/topics.md shows (a test keeps them equal)."""
    rows = ["| parameter | default | meaning |", "| --- | --- | --- |"]
    for p in params:
        rows.append(f"| `{p.name}` | `{p.default!r}` | {p.help} |")
    return "\n".join(rows)


def add_param_option(parser: argparse.ArgumentParser, param: Param, *, also: str = "") -> None:
    """Add ``param.flag`` to ``parser`` with the parameter's default, type, choices and help
    (``also`` is appended to the help, e.g. which nodes receive it). A bool is a switch."""
    text = param.help + (f" ({also})" if also else "")
    if isinstance(param.default, bool):
        if param.default:
            raise ValueError(f"{param.name}: a switch for a parameter that defaults to true")
        parser.add_argument(param.flag, action="store_true", help=text)
        return
    parser.add_argument(
        param.flag,
        type=type(param.default),
        default=param.default,
        choices=param.choices,
        help=text,
    )


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """Split argv into (own CLI args, args for rclpy.init).

    rcl's own parser finds the ROS arguments (``--ros-args ... [--]``, several blocks allowed),
    so own flags may come before ``--ros-args`` or after its closing ``--``. rclpy.init gets
    everything: it ignores what is not a ROS argument.
    """
    argv = list(argv)
    try:
        from rclpy.utilities import remove_ros_args

        own = list(remove_ros_args(["prog", *argv]))[1:]
    except Exception:  # e.g. an unreadable params file: rclpy.init reports it properly
        own = argv[: argv.index(ROS_ARGS)] if ROS_ARGS in argv else argv
    return own, argv


def fail(prog: str, message: str) -> NoReturn:
    """A command-line error: one line ``prog: error: message`` on stderr, exit status 2."""
    print(f"{prog}: error: {message}", file=sys.stderr, flush=True)
    raise SystemExit(2)


def doc_help(doc: str) -> dict[str, str]:
    """``description`` (the docstring's first paragraph, re-wrapped) and ``epilog`` (the rest,
    as written) of an ArgumentParser made from a module docstring."""
    first, _, rest = doc.strip().partition("\n\n")
    return {"description": textwrap.fill(" ".join(first.split()), 79), "epilog": rest}


class HelpFormatter(argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
    """``--help`` with the description and epilog as written and each option's default (none
    shown for a switch, an empty or a None default)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        d = action.default
        if d is None or d is False or d == "" or d == argparse.SUPPRESS or "%(default)" in text:
            return text
        return super()._get_help_string(action)


def parser_for(prog: str, description: str, params: Sequence[Param]) -> argparse.ArgumentParser:
    """A node's ``--help`` parser: its own flags, its ROS parameters in the epilog."""
    lines = [
        "ROS parameters (--ros-args -p name:=value, or --params-file config/nodes/<file>.yaml):"
    ]
    for p in params:
        choices = f", one of {', '.join(map(str, p.choices))}" if p.choices else ""
        lines.append(f"  {p.name:<22} {p.help} (default: {p.default!r}{choices})")
    lines.append("")
    lines.append(
        f"example: python -m ivrl_ros.nodes.{prog} --ros-args -r __ns:=/ugv_0 -p name:=value"
    )
    return argparse.ArgumentParser(
        prog=prog,
        description=description,
        epilog="\n".join(lines),
        formatter_class=HelpFormatter,
    )


def declare(node, params: Sequence[Param]) -> dict[str, Any]:
    """Declare ``params`` on ``node`` (with descriptions) and return their current values."""
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.exceptions import InvalidParameterTypeException
    from rclpy.parameter import Parameter

    overrides = getattr(node, "_parameter_overrides", {})
    out = {}
    for p in params:
        given = overrides.get(p.name)
        if isinstance(p.default, float) and given is not None:
            if given.type_ == Parameter.Type.INTEGER:  # -p timeout:=1 means 1.0
                overrides[p.name] = Parameter(p.name, Parameter.Type.DOUBLE, float(given.value))
        try:
            node.declare_parameter(p.name, p.default, ParameterDescriptor(description=p.help))
        except InvalidParameterTypeException:
            msg = (
                f"parameter {p.name} must be a {type(p.default).__name__} "
                f"(like its default {p.default!r}), got {given.value!r}"
            )
            node.get_logger().error(msg)
            raise SystemExit(f"{node.get_name()}: {msg}") from None
        out[p.name] = node.get_parameter(p.name).value
        if p.choices is not None and out[p.name] not in p.choices:
            msg = f"parameter {p.name} must be one of {p.choices}, got {out[p.name]!r}"
            node.get_logger().error(msg)
            raise SystemExit(f"{node.get_name()}: {msg}")
    # rclpy silently ignores overrides of undeclared parameters: a typo must fail loudly
    unknown = sorted(set(getattr(node, "_parameter_overrides", {})) - set(node._parameters))
    if unknown:
        known = ", ".join(p.name for p in params)
        msg = f"unknown parameter(s) {', '.join(unknown)} for {node.get_name()} (known: {known})"
        node.get_logger().error(msg)
        raise SystemExit(f"{node.get_name()}: {msg}")
    return out


def guarded(log, what: str, fn: Callable) -> Callable:
    """``fn`` as a callback that never takes the node down: an unexpected exception (a bug, or
    input no check foresaw) is logged as an error with ``what`` and the node keeps spinning."""

    def cb(*args):
        try:
            return fn(*args)
        except Exception as e:
            log.error(f"unexpected error in {what} ({type(e).__name__}: {e}); input ignored")

    return cb


class RejectionLog:
    """Logs rejected messages per topic: the first at once, then at most one line a second
    with the count of those not logged since (a flood of bad input cannot flood the log).
    Given the ``node``, a timer logs what was held back once its second has passed, so the
    last of a burst is never left unsaid (before, it waited for the next rejection)."""

    def __init__(self, logger, every_s: float = 1.0, node=None):
        self.logger, self.every_s = logger, every_s
        self.last: dict[str, float] = {}
        self.quiet: Counter = Counter()
        self.held: dict[str, tuple[Exception, bool]] = {}  # the latest held back, per topic
        self._lock = threading.Lock()
        if node is not None:
            node.create_timer(every_s, self.flush)

    def reject(self, topic: str, error: Exception, warn: bool = False) -> None:
        """Log (or count, within ``every_s`` of the last line for ``topic``) one rejection,
        as an error (``warn``: a warning)."""
        now = time.monotonic()
        with self._lock:
            if now - self.last.get(topic, -1e9) < self.every_s:
                self.quiet[topic] += 1
                self.held[topic] = (error, warn)
                return
            self._log(topic, error, warn, now, self.quiet.pop(topic, 0))

    def flush(self) -> None:
        """Log the latest held-back rejection of each topic whose quiet second has passed."""
        now = time.monotonic()
        with self._lock:
            for topic in [t for t in self.held if now - self.last[t] >= self.every_s]:
                error, warn = self.held[topic]
                self._log(topic, error, warn, now, self.quiet.pop(topic, 0) - 1)

    def _log(self, topic: str, error: Exception, warn: bool, now: float, more: int) -> None:
        self.held.pop(topic, None)
        self.last[topic] = now
        since = f" (+{more} more rejected on this topic since the last line)" if more else ""
        line = f"rejected message on {topic}: {error}{since}"
        if warn:  # two call sites: rclpy fixes a call site's severity at its first call
            self.logger.warn(line)
        else:
            self.logger.error(line)


def key_from(path: str) -> bytes | None:
    """The shared weights key: from ``path`` if set, else from the file named by
    ``$IVRL_WEIGHTS_KEY_FILE``, else None (no authentication). Raises SystemExit when the file
    cannot be used: a node configured for a key never runs without it."""
    import os

    from ivrl_ros.learning.deploy.blobs import WeightBlobError, load_key  # torch-free

    path = path or os.environ.get(KEY_ENV, "")
    if not path:
        return None
    try:
        return load_key(path)
    except WeightBlobError as e:
        raise SystemExit(str(e)) from None


#: environment variable naming the shared weights key file (the ``weights_key_file`` fallback)
KEY_ENV = "IVRL_WEIGHTS_KEY_FILE"


def make_executor(context=None):
    """The executor every node spins: rclpy's C++ EventsExecutor (far less per-callback overhead
    than the Python SingleThreadedExecutor), driven by ``spin_once(timeout)`` loops because its
    ``spin()`` busy-waits in rclpy 7.1. ``IVRL_EXECUTOR=single`` selects the Python one."""
    import os

    if os.environ.get("IVRL_EXECUTOR", "events") == "single":
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor(context=context)
    from rclpy.experimental import EventsExecutor

    return EventsExecutor(context=context)


def run_node(
    make_node: Callable[[], Any], ros_args: list[str], spin: Callable | None = None
) -> int:
    """Init rclpy with ``ros_args``, build the node, spin until Ctrl-C / shutdown, exit cleanly.

    ``spin(node, executor)`` replaces the default loop (``spin_once`` with a timeout: the
    rclpy 7.1 executors' ``spin()`` variants either busy-wait or are slow).
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    from ivrl_ros.nodes.dds_profile import use_project_profile

    use_project_profile()
    rclpy.init(args=["node"] + ros_args, signal_handler_options=SignalHandlerOptions.NO)
    install_stop_signals()
    node = None
    try:
        node = make_node()
        executor = make_executor()
        executor.add_node(getattr(node, "node", node))  # a Node or a wrapper holding one
        if spin is not None:
            spin(node, executor)
        else:
            while running():
                executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


def main_for(
    prog: str,
    description: str,
    params: Sequence[Param],
    make_node: Callable[[], Any],
    argv: Sequence[str] | None = None,
    extra: Callable | None = None,
    spin: Callable | None = None,
) -> int:
    """A node's ``main``: parse own args (``--help`` exits before ROS starts), then run.

    ``extra(parser)`` adds CLI flags; ``make_node(args)`` receives the parsed namespace.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    own, ros_args = split_ros_args(argv)
    parser = parser_for(prog, description, params)
    if extra is not None:
        extra(parser)
    args = parser.parse_args(own)
    return run_node(lambda: make_node(args), ros_args, spin)

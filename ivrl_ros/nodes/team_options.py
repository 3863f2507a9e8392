"""team's options: the node kinds it starts and the node parameters it forwards (built from the
nodes' ``PARAMS``: same name, default and help), then its own supervision and report options."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from types import ModuleType

from ivrl_ros.nodes import agent_node, arena_node, central_trainer
from ivrl_ros.nodes.cli import Param, add_param_option
from sim.paths import CONFIG_DIR

# config/nodes of the source tree, else of the install (one resolver: sim.paths)
CONFIG_NODES = CONFIG_DIR / "nodes"


@dataclass(frozen=True)
class NodeKind:
    """A kind of node the team starts: its module (``PARAMS``, ``main``) and params file."""

    module: ModuleType
    params_file: str  # <config-dir>/<params_file>.yaml

    @property
    def executable(self) -> str:
        """The executable's name, = the module's (``python -m ivrl_ros.nodes.<name>``)."""
        return self.module.__name__.rsplit(".", 1)[1]


NODES = {
    "arena": NodeKind(arena_node, "arena"),
    "agent": NodeKind(agent_node, "agent"),
    "trainer": NodeKind(central_trainer, "central_trainer"),
}


@dataclass(frozen=True)
class Forward:
    """A team option that sets the same-named parameter of each node kind in ``nodes``."""

    name: str
    nodes: tuple[str, ...]

    def param(self) -> Param:
        """The parameter as the first node declares it (default, help, choices)."""
        return next(p for p in NODES[self.nodes[0]].module.PARAMS if p.name == self.name)


FORWARDED = (
    Forward("scenario", ("arena", "trainer")),
    Forward("algorithm", ("trainer",)),
    Forward("mode", ("arena", "agent", "trainer")),
    Forward("seed", ("arena", "trainer")),
    Forward("algo_overrides", ("trainer",)),
    Forward("batch_episodes", ("trainer",)),
    Forward("max_policy_lag", ("trainer",)),
    Forward("step_timeout", ("arena",)),
    Forward("control_rate", ("arena",)),
    Forward("resume", ("trainer",)),
    Forward("init_checkpoint", ("trainer",)),
    Forward("checkpoint", ("agent",)),
    Forward("greedy", ("agent",)),
    Forward("backend", ("agent",)),
    Forward("weights_key_file", ("agent", "trainer", "arena")),
    Forward("exclusive_action_publisher", ("arena",)),
)


def forwarded_table() -> str:
    """The markdown table of :data:`FORWARDED` that docs/topics.md shows (a test keeps it so)."""
    rows = ["| option | sets parameter of | default | meaning |", "| --- | --- | --- | --- |"]
    for f in FORWARDED:
        p = f.param()
        rows.append(
            f"| `{p.flag}` | {', '.join(NODES[n].executable for n in f.nodes)} | "
            f"`{p.default!r}` | {p.help} |"
        )
    return "\n".join(rows)


def ros_value(value) -> str:
    """A value as ``-p name:=value`` text (YAML: booleans lower case)."""
    return ("true" if value else "false") if isinstance(value, bool) else str(value)


def build_parser() -> argparse.ArgumentParser:
    """The team's options: :data:`FORWARDED` node parameters, then supervision and reports."""
    ap = argparse.ArgumentParser(
        prog="team",
        description="bring up a whole team on loopback (arena_node + one agent_node per robot "
        "+ central_trainer)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    nodes = ap.add_argument_group("node parameters (passed as -p name:=value)")
    for f in FORWARDED:
        add_param_option(
            nodes, f.param(), also="-> " + ", ".join(NODES[n].executable for n in f.nodes)
        )
    ap.add_argument(
        "--arenas",
        type=int,
        default=1,
        help="arenas feeding the one trainer: 1 = the root layout (/arena/..., "
        "/ugv_0/...); N > 1 = worlds /arena_0 ... /arena_<N-1>, each with its "
        "own robots; arena k runs seed + k",
    )
    ap.add_argument(
        "--duration",
        type=float,
        default=60.0,
        help="stop after this many seconds (0: no time limit; negative is an error)",
    )
    ap.add_argument(
        "--episodes", type=int, default=0, help="stop after this many episodes (0: no limit)"
    )
    ap.add_argument("--run-dir", default="runs/team", help="logs, checkpoint, plot and GIF go here")
    ap.add_argument(
        "--domain-id",
        type=int,
        default=None,
        help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else one no other run on this machine holds)",
    )
    ap.add_argument(
        "--no-trainer",
        action="store_true",
        help="do not start central_trainer (with --checkpoint: no learning happens)",
    )
    ap.add_argument(
        "--config-dir",
        default=str(CONFIG_NODES),
        help="folder of the nodes' --params-file YAMLs (agent, arena, central_trainer)",
    )
    ap.add_argument(
        "--max-restarts",
        type=int,
        default=5,
        help="give up (stop the team, print the end of that node's log, exit 1) when one "
        "node needs more restarts",
    )
    ap.add_argument(
        "--no-key",
        action="store_true",
        help="do not authenticate the control channel (by default every node gets "
        "--weights-key-file, else $IVRL_WEIGHTS_KEY_FILE, else a fresh key in "
        "<run-dir>/weights.key)",
    )
    ap.add_argument(
        "--progress-every", type=float, default=5.0, help="seconds between progress lines"
    )
    ap.add_argument("--no-gif", action="store_true", help="skip the rendered episode GIF")
    ap.add_argument("--no-plot", action="store_true", help="skip the learning curve PNG")
    ap.add_argument(
        "--record",
        action="store_true",
        help="record every team topic to <run-dir>/bag (rosbag2 MCAP, ivrl_record)",
    )
    return ap

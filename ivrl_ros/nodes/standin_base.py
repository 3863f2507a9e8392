"""standin_base: stand-in robot bases for tests, on wall time (not the arena, not pymunk).

    python -m ivrl_ros.nodes.standin_base --ros-args -p scenario:=cooperative_mission

Each robot (``robots``, default the scenario's team) is a ``sim.standin.motion.StandinBase``:
a differential drive (UGV: acceleration and turn-rate limits) or a velocity-lag model (UAV),
with the scenario's top speeds and radii, walls and (for UGVs) obstacles. It takes
``<robot>/cmd_vel`` (``geometry_msgs/Twist``: ``agent_node``'s world-frame velocity setpoint,
linear.x east, linear.y north) and ``<robot>/action`` (the mission's "go to target j" actions,
which have no ``cmd_vel``: the base heads for target j of ``/world/entities``, as a navigation
stack would take a goal), applies them ``latency`` s later, stops after ``cmd_timeout`` s without
a command, and publishes ``<robot>/odom`` (``nav_msgs/Odometry``) at ``rate`` Hz with
``pos_noise`` / ``heading_noise``. ``<robot>/initialpose`` puts a base at its episode start;
obstacle markers on ``/world/entities`` replace the scenario's map (a map drawn per episode).
Robot time runs ``time_scale`` times faster than the wall clock (all durations above are robot
time). One process may run the whole team (fewer processes on a test machine) or one robot.
"""

from __future__ import annotations

import numpy as np

from ivrl_ros.nodes import bridge_contract as bc
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import qos
from ivrl_ros.nodes.cli import Param, RejectionLog, declare, guarded, main_for
from ivrl_ros.nodes.diagnostics import OK, WARN, Diagnostics

PARAMS = (
    Param("scenario", "cooperative_mission", "scenario of the team (kinds, speeds, radii, map)"),
    Param("robots", "", "robots to run, space-separated (empty: the scenario's whole team)"),
    Param("rate", 20.0, "odometry messages per second (wall clock)"),
    Param("time_scale", 1.0, "robot seconds per wall-clock second"),
    Param("latency", 0.0, "seconds from a command to its effect"),
    Param("cmd_timeout", 1.0, "seconds without a command after which a base stops"),
    Param("pos_noise", 0.0, "std of the odometry position noise, m"),
    Param("heading_noise", 0.0, "std of the odometry heading noise, rad"),
    Param("max_accel", 4.0, "acceleration limit, m/s^2"),
    Param("max_turn_rate", 3.0, "UGV turn-rate limit, rad/s"),
    Param("uav_tau", 0.25, "UAV velocity time constant, s"),
    Param("seed", 0, "seed of the odometry noise"),
)


class StandinBases:
    """The stand-in bases of the team (or some robots of it) and their topics."""

    def __init__(self, args=None):
        from geometry_msgs.msg import PoseWithCovarianceStamped, Twist
        from nav_msgs.msg import Odometry
        from rclpy.node import Node
        from std_msgs.msg import Int32MultiArray
        from visualization_msgs.msg import MarkerArray

        import sim
        from sim.actions import N_BASIC_ACTIONS
        from sim.bridge_world import config_boxes
        from sim.standin.motion import BaseParams, StandinBase

        self.node = node = Node("standin_base")
        self.p = p = declare(node, PARAMS)
        self.log = node.get_logger()
        env = sim.make_env(p["scenario"])
        info = env.get_env_info()
        names = list(info["agent_names"])
        self.robots = p["robots"].split() or names
        unknown = sorted(set(self.robots) - set(names))
        if unknown or not (p["rate"] > 0 and p["time_scale"] > 0):
            msg = (
                f"robots {unknown} are not in {p['scenario']} ({', '.join(names)})"
                if unknown
                else "rate and time_scale must be > 0"
            )
            self.log.error(msg)
            raise SystemExit(f"standin_base: {msg}")
        self.size = (env.arena.width, env.arena.height)
        self.boxes = boxes = np.array(config_boxes(env.config.world.obstacles)).reshape(-1, 4)
        self.n_basic = N_BASIC_ACTIONS
        self.bases = {}
        for k, r in enumerate(self.robots):
            i = names.index(r)
            try:
                bp = BaseParams(
                    info["agent_kinds"][i],
                    float(env.units.speed[i]),
                    float(env.units.radius[i]),
                    max_accel=float(p["max_accel"]),
                    max_turn_rate=float(p["max_turn_rate"]),
                    tau=float(p["uav_tau"]),
                    latency=float(p["latency"]),
                    cmd_timeout=float(p["cmd_timeout"]),
                    pos_noise=float(p["pos_noise"]),
                    heading_noise=float(p["heading_noise"]),
                )
            except ValueError as e:
                self.log.error(str(e))
                raise SystemExit(f"standin_base: {e}") from None
            b = StandinBase(bp, self.size, boxes, seed=int(p["seed"]) * 1000 + k)
            b.place(*env.pos[i])
            self.bases[r] = b
        self.targets: dict[int, tuple[float, float]] = {}  # known, unrescued targets
        self.n_targets = max(0, int(info["n_actions"]) - N_BASIC_ACTIONS)
        self.rejections = RejectionLog(self.log, node=self.node)
        self.rejected = 0
        w = tc.check_world(node.get_namespace())
        g = lambda what, fn: guarded(self.log, f"standin_base: {what}", fn)
        sensor = qos.step_qos("free")
        self.pub_odom, self.subs = {}, []
        for r in self.robots:
            self.pub_odom[r] = node.create_publisher(
                Odometry, tc.robot_topic(r, tc.ODOM, w), sensor
            )
            for mtype, name, cb, q in (
                (Twist, tc.CMD_VEL, self.on_cmd, qos.VIZ_QOS),
                (Int32MultiArray, tc.ACTION, self.on_action, sensor),
                (PoseWithCovarianceStamped, bc.INITIAL_POSE, self.on_initial_pose, qos.EVENTS_QOS),
            ):
                topic = tc.robot_topic(r, name, w)
                self.subs.append(
                    node.create_subscription(
                        mtype,
                        topic,
                        g(f"{name} of {r}", lambda m, r=r, t=topic, cb=cb: cb(r, t, m)),
                        q,
                    )
                )
        self.subs.append(
            node.create_subscription(
                MarkerArray,
                tc.world_topic(w, bc.WORLD_ENTITIES),
                g("world entities", self.on_world),
                qos.VIZ_QOS,
            )
        )
        self.last_wall = self.now()
        self.timer = node.create_timer(1.0 / float(p["rate"]), g("odometry timer", self.tick))
        self.diagnostics = Diagnostics(node, "standin_base", self.report)
        self.log.info(
            f"standin_base: {', '.join(self.robots)} ({p['scenario']}), latency "
            f"{p['latency']:g} s, noise {p['pos_noise']:g} m, time x{p['time_scale']:g}"
        )

    def now(self) -> float:
        """Wall time of this node's clock, s."""
        return self.node.get_clock().now().nanoseconds * 1e-9

    def reject(self, topic: str, err: Exception) -> None:
        """Count and log (rate-limited) one rejected message."""
        self.rejected += 1
        self.rejections.reject(topic, f"{err} [{self.rejected} rejected so far]")

    def report(self) -> tuple[int, str, dict]:
        """``/diagnostics``: the bases' navigation goals and the messages rejected; WARN while
        input is being rejected."""
        rate, rejecting = self.diagnostics.rejections(self.rejected)
        values = {
            "robots": len(self.bases),
            "navigating": sum(b.navigating for b in self.bases.values()),
            "known_targets": len(self.targets),
            "goals_awaited": sum(b.awaited for b in self.bases.values()),
            "rejected": self.rejected,
            "rejected_per_s": rate,
        }
        if rejecting:
            return WARN, f"rejecting input ({self.rejected} messages so far)", values
        return OK, f"{len(self.bases)} bases", values

    def on_cmd(self, robot: str, topic: str, msg) -> None:
        v = (msg.linear.x, msg.linear.y)
        if not all(np.isfinite(v)):
            return self.reject(topic, tc.ContractError(f"cmd_vel: non-finite velocity {v}"))
        self.bases[robot].take_cmd_vel(*v)

    def on_action(self, robot: str, topic: str, msg) -> None:
        try:
            rec = tc.decode_action(msg)
        except tc.ContractError as e:
            return self.reject(topic, e)
        j = rec.action - self.n_basic
        self.bases[robot].take_target(j if 0 <= j < self.n_targets else None, self.targets)

    def on_initial_pose(self, robot: str, topic: str, msg) -> None:
        try:
            x, y, heading = bc.decode_initial_pose(msg, self.size)
        except tc.ContractError as e:
            return self.reject(topic, e)
        self.bases[robot].place(x, y, heading)

    def on_world(self, msg) -> None:
        try:
            ent = bc.decode_world(msg, self.n_targets)
        except tc.ContractError as e:
            return self.reject(bc.WORLD_ENTITIES, e)
        pend = np.flatnonzero(ent.known & ~ent.rescued)
        self.targets = {int(j): tuple(ent.targets[j]) for j in pend}
        for b in self.bases.values():
            b.update_targets(self.targets)
        if ent.boxes is not None and not np.array_equal(ent.boxes, self.boxes):
            self.boxes = ent.boxes  # this episode's map (standin_referee publish_obstacles)
            for b in self.bases.values():
                b.set_obstacles(self.boxes)

    def tick(self) -> None:
        """Advance every base by the elapsed robot time and publish its odometry."""
        now = self.now()
        dt = max(0.0, now - self.last_wall) * float(self.p["time_scale"])
        self.last_wall = now
        for r, b in self.bases.items():
            b.advance(dt)
            x, y, heading, vx, vy = b.odometry()
            self.pub_odom[r].publish(bc.encode_odom(r, now, x, y, heading, vx, vy))

    def destroy_node(self) -> None:
        self.node.destroy_node()


def main(argv=None) -> int:
    """``standin_base`` executable."""
    return main_for("standin_base", __doc__.splitlines()[0], PARAMS, StandinBases, argv)


if __name__ == "__main__":
    raise SystemExit(main())

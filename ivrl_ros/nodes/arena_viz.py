"""The arena node's visual outputs on ROS: ``/clock`` (sim time), each robot's ``odom`` and
``/arena/markers`` (built by ``world.WorldView``), with the robots' ``needs`` read for the
markers' bar charts only once someone views them, so a team nobody watches pays nothing.
"""

from __future__ import annotations

from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import qos
from ivrl_ros.nodes.cli import guarded
from ivrl_ros.nodes.world import WorldView


class ArenaViz:
    """Publishers of one arena's visual topics (in its world ``world_ns``) over its env."""

    def __init__(self, node, env, world_ns: str, step_qos, viz_every: int) -> None:
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Clock
        from visualization_msgs.msg import MarkerArray

        self.node, self.log = node, node.get_logger()
        info = env.get_env_info()
        self.names, self.n_needs = list(info["agent_names"]), int(info["n_needs"])
        self.world_ns, self.step_qos, self.every = world_ns, step_qos, viz_every
        self.world = WorldView(env)
        self.pub_odom = [
            node.create_publisher(Odometry, tc.robot_topic(r, tc.ODOM, world_ns), qos.VIZ_QOS)
            for r in self.names
        ]
        at = lambda name: tc.world_topic(world_ns, name)
        self.pub_markers = node.create_publisher(MarkerArray, at(tc.ARENA_MARKERS), qos.VIZ_QOS)
        self.pub_clock = node.create_publisher(Clock, at(tc.CLOCK), qos.VIZ_QOS)
        self.needs_subs: list | None = None  # made once someone reads /arena/markers
        self.episode = -1  # needs records of other episodes are not drawn
        self.odom_step = 0  # steps_total at the last published odometry

    def reset(self, episode: int) -> None:
        """A new episode: zero velocities, no needs bars until its robots' records arrive."""
        self.episode = episode
        self.world.reset()

    def publish(self, sim_time: float, step: int, steps_total: int, step_seconds: float) -> None:
        """``/clock`` every step; odometry and markers every ``viz_every`` steps, if read."""
        from builtin_interfaces.msg import Time
        from rosgraph_msgs.msg import Clock

        sec = int(sim_time)
        stamp = Time(sec=sec, nanosec=int(round((sim_time - sec) * 1e9)) % 1_000_000_000)
        qos.publish_if_read(self.pub_clock, lambda: Clock(clock=stamp))
        if self.every <= 0 or step % self.every:
            return
        if any(p.get_subscription_count() for p in self.pub_odom):
            # velocity over the steps since the last published odometry
            dt = step_seconds * max(1, steps_total - self.odom_step)
            self.odom_step = steps_total
            for i, odom in enumerate(self.world.odometry(stamp, dt)):
                self.pub_odom[i].publish(odom)
        if self.pub_markers.get_subscription_count() > 0:
            if self.needs_subs is None:
                self.watch_needs()
            self.pub_markers.publish(self.world.markers(stamp))

    def watch_needs(self) -> None:
        """Subscribe to every robot's ``needs`` (for the markers' bar charts)."""
        from std_msgs.msg import Float32MultiArray

        def on_needs(i: int, msg) -> None:
            try:
                rec = tc.decode_needs(msg, self.n_needs)
            except tc.ContractError as e:
                self.log.error(f"arena: rejected {self.names[i]} {e}")
                return
            if rec.episode == self.episode:
                self.world.set_needs(i, rec.values)

        self.needs_subs = [
            self.node.create_subscription(
                Float32MultiArray,
                tc.robot_topic(r, tc.NEEDS, self.world_ns),
                guarded(self.log, f"needs callback of {r}", lambda m, i=i: on_needs(i, m)),
                self.step_qos,
            )
            for i, r in enumerate(self.names)
        ]

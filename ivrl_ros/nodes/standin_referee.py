"""standin_referee: scores mission episodes from the robots' odometry (stand-in for what a real
deployment gets from perception, an operator and the robots' battery monitors).

    python -m ivrl_ros.nodes.standin_referee --ros-args -p scenario:=cooperative_mission -p episodes:=3

Before the first episode it waits (``wait_for_robots``) for every robot's odometry, a publisher
and a reader of every robot's ``obs`` (the bridge and the agent) and a match with every reader of
``/arena/episode``. Per episode e it draws the world as the arena does (``sim.episode_seed(seed, e)``: start poses,
targets, station, batteries), puts each stand-in base there (``<robot>/initialpose``), waits until
every robot's odometry is there (``place_timeout``), publishes the start on ``/arena/episode``
(the arena's JSON events, so ``agent_node`` and ``obs_bridge`` follow its numbering), then every
``step_seconds`` of robot time scores one step with ``sim.standin.referee.MissionReferee`` from
the latest odometry and publishes each ``<robot>/battery`` and the perceived ``/world/entities``
(discovered targets with their status, the station; with ``publish_obstacles`` the obstacles).
An episode ends when every target is rescued, every robot is dead or after the episode limit:
its end event carries the result (``battle_won``, ``enemies_killed`` = targets rescued,
``n_enemies``, ``allies_dead``, ``steps``, ``return``, ``episode_limit``).
"""

from __future__ import annotations

import time

import numpy as np

from ivrl_ros.nodes import bridge_contract as bc
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import qos
from ivrl_ros.nodes.cli import Param, RejectionLog, declare, guarded, main_for
from ivrl_ros.nodes.diagnostics import OK, WARN, Diagnostics

PARAMS = (
    Param("scenario", "cooperative_mission", "mission scenario to referee"),
    Param("seed", 0, "run seed: episode e is drawn with sim.episode_seed(seed, e)"),
    Param("episodes", 0, "stop after this many episodes (0 = run until shut down)"),
    Param("first_episode", 0, "number of the first episode"),
    Param("step_seconds", 0.0, "robot time per scored step (0: the scenario's step)"),
    Param("time_scale", 1.0, "robot seconds per wall-clock second"),
    Param(
        "wait_for_robots",
        30.0,
        "wall seconds to wait before the first episode for every robot's odometry, "
        "a bridge and an agent on its obs, and every reader of /arena/episode",
    ),
    Param(
        "episode_readers",
        0,
        "also wait for this many matched readers of /arena/episode (bridge, agents, a monitor)",
    ),
    Param("place_timeout", 5.0, "wall seconds to wait for the bases at an episode's start pose"),
    Param("place_tolerance", 0.3, "m: a base is at its start pose within this distance"),
    Param("publish_obstacles", False, "also publish the obstacle boxes on /world/entities"),
)


class StandinReferee:
    """Episode bookkeeping and scoring over ROS around a :class:`MissionReferee`."""

    def __init__(self, args=None):
        from geometry_msgs.msg import PoseWithCovarianceStamped
        from nav_msgs.msg import Odometry
        from rclpy.node import Node
        from sensor_msgs.msg import BatteryState
        from std_msgs.msg import String
        from visualization_msgs.msg import MarkerArray

        from sim.standin.referee import MissionReferee

        self.node = node = Node("standin_referee")
        self.p = p = declare(node, PARAMS)
        self.log = node.get_logger()
        try:
            self.ref = MissionReferee(p["scenario"], seed=int(p["seed"]))
        except ValueError as e:
            self.log.error(str(e))
            raise SystemExit(f"standin_referee: {e}") from None
        env = self.ref.env
        self.names = list(env.agent_names)
        self.size = (env.arena.width, env.arena.height)
        self.station_radius = float(env.mission.station_radius)
        self.world_ns = w = tc.check_world(node.get_namespace())
        n = len(self.names)
        self.odom: list[bc.Pose2D | None] = [None] * n
        self.rejections = RejectionLog(self.log, node=self.node)
        self.rejected = 0
        sensor = qos.step_qos("free")
        g = lambda what, fn: guarded(self.log, f"standin_referee: {what}", fn)
        self.pub_bat = [
            node.create_publisher(BatteryState, tc.robot_topic(r, bc.BATTERY, w), sensor)
            for r in self.names
        ]
        self.pub_pose = [
            node.create_publisher(
                PoseWithCovarianceStamped, tc.robot_topic(r, bc.INITIAL_POSE, w), qos.EVENTS_QOS
            )
            for r in self.names
        ]
        self.pub_world = node.create_publisher(
            MarkerArray, tc.world_topic(w, bc.WORLD_ENTITIES), qos.VIZ_QOS
        )
        self.pub_episode = node.create_publisher(
            String, tc.world_topic(w, tc.ARENA_EPISODE), qos.EVENTS_HISTORY_QOS
        )
        self.subs = [
            node.create_subscription(
                Odometry,
                tc.robot_topic(r, tc.ODOM, w),
                g(f"odom of {r}", lambda m, i=i: self.on_odom(i, m)),
                sensor,
            )
            for i, r in enumerate(self.names)
        ]
        self.period = (float(p["step_seconds"]) or float(env.dt)) / float(p["time_scale"])
        self.episode = int(p["first_episode"]) - 1
        self.episodes_done = 0
        self.phase = "wait"  # wait (robots) -> place -> run -> place ... -> finished
        self.deadline = time.monotonic() + float(p["wait_for_robots"])
        self.start_pos = np.zeros((n, 2))
        self.results: list[dict] = []
        self.timer = node.create_timer(self.period, g("step timer", self.tick))
        self.diagnostics = Diagnostics(node, "standin_referee", self.report)
        self.place_timer = node.create_timer(0.05, g("placing timer", self.check_placed))
        self.log.info(
            f"standin_referee: {p['scenario']}, {n} robots, a step every {self.period:.3f} s"
        )

    def report(self) -> tuple[int, str, dict]:
        """``/diagnostics``: the referee's phase, episodes scored and odometry rejected; WARN
        while input is being rejected."""
        rate, rejecting = self.diagnostics.rejections(self.rejected)
        values = {
            "phase": self.phase,
            "episode": self.episode,
            "episodes_done": self.episodes_done,
            "won": sum(bool(r["battle_won"]) for r in self.results),
            "rejected": self.rejected,
            "rejected_per_s": rate,
        }
        if rejecting:
            return WARN, f"rejecting odometry ({self.rejected} messages so far)", values
        return OK, f"{self.phase}: episode {self.episode}", values

    def on_odom(self, i: int, msg) -> None:
        try:
            self.odom[i] = bc.decode_odom(msg, self.size)
        except tc.ContractError as e:
            self.rejected += 1
            self.rejections.reject(
                self.subs[i].topic_name, f"{e} [{self.rejected} rejected so far]"
            )

    def now(self) -> float:
        """Wall time of this node's clock, s."""
        return self.node.get_clock().now().nanoseconds * 1e-9

    @property
    def finished(self) -> bool:
        return self.p["episodes"] > 0 and self.episodes_done >= self.p["episodes"]

    def team_missing(self) -> list[str]:
        """Who the first episode still waits for: odometry of every robot, a publisher (the
        bridge) and a reader (the agent) of every robot's obs, and a match with every reader
        of the episode events (so nobody misses the first start)."""
        out = [f"odometry of {r}" for r, o in zip(self.names, self.odom) if o is None]
        node, w = self.node, self.world_ns
        for r in self.names:
            obs = tc.robot_topic(r, tc.OBS, w)
            if node.count_publishers(obs) == 0 or node.count_subscribers(obs) == 0:
                out.append(f"a bridge and an agent on {obs}")
        readers = len(node.get_subscriptions_info_by_topic(self.pub_episode.topic_name))
        readers = max(readers, 1, int(self.p["episode_readers"]))
        if self.pub_episode.get_subscription_count() < readers:
            out.append(f"readers of {self.pub_episode.topic_name}")
        return out

    # -- episodes ----------------------------------------------------------------------------
    def begin_placing(self) -> None:
        """Draw the next episode and send every base to its start pose."""
        self.episode += 1
        self.start_pos = self.ref.reset(self.episode)
        t = self.now()
        for i, pub in enumerate(self.pub_pose):
            pub.publish(bc.encode_initial_pose(t, *self.start_pos[i]))
        self.placed_after = t
        self.phase = "place"
        self.deadline = time.monotonic() + float(self.p["place_timeout"])

    def check_placed(self) -> None:
        """Start the episode once every base reports its start pose (or after the timeout)."""
        if self.phase == "wait":
            missing = self.team_missing()
            if not missing or time.monotonic() > self.deadline:
                if missing:
                    self.log.error(
                        f"after {self.p['wait_for_robots']:g} s still missing: "
                        f"{'; '.join(missing)}; starting anyway"
                    )
                self.begin_placing()
            return
        if self.phase != "place":
            return
        tol = float(self.p["place_tolerance"])
        far = [
            r
            for r, o, s in zip(self.names, self.odom, self.start_pos)
            if o is None or o.stamp < self.placed_after or np.hypot(o.x - s[0], o.y - s[1]) > tol
        ]
        if far and time.monotonic() < self.deadline:
            return
        if far:
            self.log.error(
                f"episode {self.episode}: {', '.join(far)} not at the start pose after "
                f"{self.p['place_timeout']:g} s; starting anyway"
            )
        t = self.now()
        self.pub_episode.publish(
            tc.encode_json(
                {"event": "start", "episode": self.episode, "seed": self.ref.seed, "time": t}
            )
        )
        self.publish_world(t)
        self.phase = "run"

    def publish_world(self, t: float) -> None:
        """Each robot's battery and the perceived world, stamped ``t``."""
        w = self.ref.perceived()
        for i, pub in enumerate(self.pub_bat):
            pub.publish(bc.encode_battery(t, float(w.battery[i])))
        boxes = w.boxes if self.p["publish_obstacles"] else None
        self.pub_world.publish(
            bc.encode_world(t, w.targets, w.known, w.rescued, w.station, self.station_radius, boxes)
        )

    def tick(self) -> None:
        """Score one step from the latest odometry; end the episode when it is over."""
        if self.phase != "run":
            return
        pos = np.array([s if o is None else (o.x, o.y) for o, s in zip(self.odom, self.start_pos)])
        speed = np.array([0.0 if o is None else o.speed for o in self.odom])
        r = self.ref.tick(pos, speed)
        t = self.now()
        self.publish_world(t)
        if r.done:
            self.end_episode(r, t)

    def end_episode(self, r, t: float) -> None:
        """Publish the end event with the result; start the next episode unless finished."""
        result = {
            "event": "end",
            "episode": self.episode,
            "steps": self.ref.t,
            "return": self.ref.total_return,
            "battle_won": bool(r.won),
            "enemies_killed": self.ref.rescued_count,
            "n_enemies": self.ref.n_targets,
            "allies_dead": self.ref.dead_count,
            "episode_limit": bool(r.episode_limit),
            "time": t,
        }
        self.pub_episode.publish(tc.encode_json(result))
        self.results.append(result)
        self.episodes_done += 1
        self.log.info(
            f"episode {self.episode}: {'won' if r.won else 'not won'}, rescued "
            f"{result['enemies_killed']}/{result['n_enemies']} targets in {result['steps']} "
            f"steps, {result['allies_dead']} robots dead, return {result['return']:.2f}"
        )
        if self.finished:
            self.phase = "finished"
            self.diagnostics.publish()  # the last report: the node exits right after
        else:
            self.begin_placing()

    def destroy_node(self) -> None:
        self.node.destroy_node()


def spin(ref: StandinReferee, executor) -> None:
    """Spin until shut down or ``episodes`` are done (then let the last messages drain)."""
    from ivrl_ros.nodes.cli import running

    while running() and not ref.finished:
        executor.spin_once(timeout_sec=0.1)
    end = time.monotonic() + 0.5
    while running() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)


def main(argv=None) -> int:
    """``standin_referee`` executable."""
    return main_for(
        "standin_referee", __doc__.splitlines()[0], PARAMS, StandinReferee, argv, spin=spin
    )


if __name__ == "__main__":
    raise SystemExit(main())

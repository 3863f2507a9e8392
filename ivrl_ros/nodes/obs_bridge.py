"""obs_bridge: every robot's observation and action mask from standard robot messages.

    python -m ivrl_ros.nodes.obs_bridge --ros-args -p scenario:=cooperative_mission

Subscribes each robot's ``<robot>/odom`` (``nav_msgs/Odometry``) and ``<robot>/battery``
(``sensor_msgs/BatteryState``), the perceived world ``/world/entities``
(``visualization_msgs/MarkerArray``: known targets with their status, the station, optionally the
obstacles) and the episode events ``/arena/episode``; takes the obstacle map from its
``obstacles`` parameter (a params file) or the world topic. On a timer (one step every
``step_seconds`` of robot time, free-running) it builds the world state and publishes each
robot's ``<robot>/obs`` ([episode, step, final, obs, avail], sensor-data QoS, as ``arena_node
mode:=free``) with the scenario's own observation code (``sim.bridge_world``), so ``agent_node
mode:=free`` runs unchanged.

One node for the team: each observation holds every teammate's position and battery, so every
robot's observation needs every robot's topics anyway, and one process computes them from one
consistent snapshot per step; ``robots`` restricts which observations it publishes (one bridge
per robot on a real team). A step is published only when every input is fresh (stamped after
the episode's start and within ``max_age`` s; a robot that reported an empty battery is dead for
the rest of the episode, as in the arena, and needs no further input); bad input (NaN or outside
the world, unknown entity ids or kinds, out-of-order, stale or future stamps) is rejected per
message with one rate-limited line naming the topic and the reason, and counted.
"""

from __future__ import annotations

from collections import Counter, deque

import numpy as np

from ivrl_ros.nodes import bridge_contract as bc
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import qos
from ivrl_ros.nodes.cli import Param, RejectionLog, declare, guarded, main_for
from ivrl_ros.nodes.diagnostics import OK, WARN, Diagnostics

PARAMS = (
    Param("scenario", "cooperative_mission", "mission scenario whose observations to build"),
    Param("robots", "", "robots whose obs to publish, space-separated (empty: every robot)"),
    Param("step_seconds", 0.0, "robot time per step (0: the scenario's step)"),
    Param("time_scale", 1.0, "robot seconds per wall-clock second (stand-in tests run faster)"),
    Param("max_age", 1.0, "wall-clock seconds after which an input is stale"),
    Param("max_future", 0.5, "wall-clock seconds a stamp may be ahead of this node's clock"),
    Param(
        "obstacles",
        "scenario",
        "obstacle map: 'scenario' (its config), 'world' (obstacle markers on "
        "/world/entities), 'none', or boxes 'xmin ymin xmax ymax; ...' (m)",
    ),
)


def parse_boxes(text: str) -> np.ndarray:
    """'x0 y0 x1 y1; ...' as boxes (B, 4); ValueError with the bad part otherwise."""
    out = []
    for part in filter(None, (p.strip() for p in text.split(";"))):
        try:
            v = [float(x) for x in part.replace(",", " ").split()]
        except ValueError:
            v = []
        if len(v) != 4 or not (v[0] < v[2] and v[1] < v[3]) or not np.all(np.isfinite(v)):
            raise ValueError(f"obstacle {part!r} is not 'xmin ymin xmax ymax' with min < max")
        out.append(v)
    return np.array(out, dtype=np.float64).reshape(-1, 4)


class ObsBridge:
    """The team's observations from odometry, battery and world entities, on a timer."""

    def __init__(self, args=None):
        from nav_msgs.msg import Odometry
        from rclpy.node import Node
        from sensor_msgs.msg import BatteryState
        from std_msgs.msg import Float32MultiArray, String
        from visualization_msgs.msg import MarkerArray

        from sim.bridge_world import MissionObserver

        self.node = node = Node("obs_bridge")
        self.p = p = declare(node, PARAMS)
        self.log = node.get_logger()
        try:
            self.observer = MissionObserver(p["scenario"])
            self.boxes = self._map(p["obstacles"])
            if not (p["time_scale"] > 0 and p["max_age"] > 0 and p["max_future"] >= 0):
                raise ValueError("time_scale and max_age must be > 0, max_future >= 0")
        except ValueError as e:
            self.log.error(str(e))
            raise SystemExit(f"obs_bridge: {e}") from None
        env = self.observer.env
        self.names = list(self.observer.info["agent_names"])
        wanted = p["robots"].split() or self.names
        unknown = sorted(set(wanted) - set(self.names))
        if unknown:
            msg = f"robots {unknown} are not in {p['scenario']} ({', '.join(self.names)})"
            self.log.error(msg)
            raise SystemExit(f"obs_bridge: {msg}")
        self.publish_for = [self.names.index(r) for r in wanted]
        self.size = (env.arena.width, env.arena.height)
        self.limit = env.episode_limit
        self.world_ns = w = tc.check_world(node.get_namespace())
        n = len(self.names)
        self.odom: list[bc.Pose2D | None] = [None] * n
        self.battery: list[tuple[float, float] | None] = [None] * n
        self.entities: bc.Entities | None = None
        self.stamps = bc.StampCheck(p["max_age"], p["max_future"])
        self.rejections = RejectionLog(self.log, node=self.node)
        self.rejected: Counter = Counter()  # per topic
        self.held: Counter = Counter()  # steps not published, per reason
        self.episode, self.step, self.active, self.since = -1, 0, False, 0.0
        self.dead: set[int] = set()  # robots whose battery ran flat in this episode
        self.published = 0
        # the age (wall s) of the oldest odometry and of the world snapshot each step was built
        # from, over the last 100 published steps: how stale the team's inputs are
        self.ages: deque = deque(maxlen=100)
        sensor = qos.step_qos("free")
        g = lambda what, fn: guarded(self.log, f"obs_bridge: {what}", fn)
        self.pub_obs = {
            i: node.create_publisher(
                Float32MultiArray, tc.robot_topic(self.names[i], tc.OBS, w), sensor
            )
            for i in self.publish_for
        }
        self.subs = []
        for i, r in enumerate(self.names):
            t_odom, t_bat = tc.robot_topic(r, tc.ODOM, w), tc.robot_topic(r, bc.BATTERY, w)
            self.subs.append(
                node.create_subscription(
                    Odometry,
                    t_odom,
                    g(f"odom of {r}", lambda m, i=i, t=t_odom: self.on_odom(i, t, m)),
                    sensor,
                )
            )
            self.subs.append(
                node.create_subscription(
                    BatteryState,
                    t_bat,
                    g(f"battery of {r}", lambda m, i=i, t=t_bat: self.on_battery(i, t, m)),
                    sensor,
                )
            )
        self.world_topic = tc.world_topic(w, bc.WORLD_ENTITIES)
        self.subs.append(
            node.create_subscription(
                MarkerArray, self.world_topic, g("world entities", self.on_world), qos.VIZ_QOS
            )
        )
        self.subs.append(
            node.create_subscription(
                String,
                tc.world_topic(w, tc.ARENA_EPISODE),
                g("episode events", self.on_episode),
                qos.EVENTS_QOS,
            )
        )
        dt = float(p["step_seconds"]) or float(env.dt)
        self.period = dt / float(p["time_scale"])
        self.timer = node.create_timer(self.period, g("step timer", self.tick))
        self.diagnostics = Diagnostics(node, "obs_bridge", self.report)
        self.log.info(
            f"obs_bridge: {p['scenario']}, observations of {', '.join(wanted)} every "
            f"{self.period:.3f} s (wall), obstacles from {p['obstacles']!r}"
        )

    def report(self) -> tuple[int, str, dict]:
        """``/diagnostics``: steps published, steps held back (per reason) and messages
        rejected (per topic); WARN while input is being rejected."""
        total = sum(self.rejected.values())
        rate, rejecting = self.diagnostics.rejections(total)
        values = {
            "episode": self.episode,
            "step": self.step,
            "steps_published": self.published,
            **self.input_ages(),
            **{f"held_{why}": k for why, k in sorted(self.held.items())},
            "rejected": total,
            "rejected_per_s": rate,
            **{f"rejected {t}": k for t, k in sorted(self.rejected.items())},
        }
        if rejecting:
            return WARN, f"rejecting input ({total} messages so far)", values
        return OK, f"episode {self.episode} step {self.step}" if self.active else "idle", values

    def input_ages(self) -> dict:
        """Mean and max age (wall s) of the inputs of the last 100 published steps (nan
        before the first)."""
        a = np.array(self.ages) if self.ages else np.full((1, 2), np.nan)
        return {
            "odom_age_mean_s": round(float(a[:, 0].mean()), 4),
            "odom_age_max_s": round(float(a[:, 0].max()), 4),
            "world_age_mean_s": round(float(a[:, 1].mean()), 4),
            "world_age_max_s": round(float(a[:, 1].max()), 4),
        }

    def _map(self, spec: str) -> np.ndarray | None:
        """The obstacle map of ``obstacles`` (None: from the world topic)."""
        if spec == "scenario":
            return self.observer.static_boxes
        if spec == "world":
            return None
        if spec == "none":
            return np.zeros((0, 4))
        return parse_boxes(spec)

    # -- input -------------------------------------------------------------------------------
    def now(self) -> float:
        """This node's clock (wall time, s)."""
        return self.node.get_clock().now().nanoseconds * 1e-9

    def reject(self, topic: str, err: Exception) -> None:
        """Count one rejected message and log it (rate-limited per topic)."""
        self.rejected[topic] += 1
        self.rejections.reject(topic, f"{err} [{self.rejected[topic]} rejected on this topic]")

    def on_odom(self, i: int, topic: str, msg) -> None:
        try:
            pose = bc.decode_odom(msg, self.size)
            self.stamps.check(topic, pose.stamp, self.now())
        except tc.ContractError as e:
            return self.reject(topic, e)
        self.odom[i] = pose

    def on_battery(self, i: int, topic: str, msg) -> None:
        try:
            rec = bc.decode_battery(msg)
            self.stamps.check(topic, rec[0], self.now())
        except tc.ContractError as e:
            return self.reject(topic, e)
        self.battery[i] = rec

    def on_world(self, msg) -> None:
        try:
            ent = bc.decode_world(msg, self.observer.n_targets)
            self.stamps.check(self.world_topic, ent.stamp, self.now())
        except tc.ContractError as e:
            return self.reject(self.world_topic, e)
        self.entities = ent

    def on_episode(self, msg) -> None:
        """The referee's (or arena's) episode events: a start opens (episode, step 0)."""
        try:
            ev = tc.decode_episode_event(msg)
            if ev["event"] == "start" and not isinstance(ev.get("time"), (int, float)):
                raise tc.ContractError("episode start without a numeric 'time'")
        except tc.ContractError as e:
            return self.reject(tc.ARENA_EPISODE, e)
        if ev["event"] == "start":
            self.episode, self.step, self.active = ev["episode"], 0, True
            self.since, self.dead = float(ev["time"]), set()
        elif ev["episode"] == self.episode:
            self.active = False

    # -- output ------------------------------------------------------------------------------
    def missing_input(self, now: float) -> str | None:
        """Why this step cannot be built yet (None: every input is fresh)."""
        max_age = float(self.p["max_age"])
        fresh = lambda stamp: stamp >= self.since and now - stamp <= max_age
        for i, r in enumerate(self.names):
            bat, odom = self.battery[i], self.odom[i]
            if i in self.dead:
                continue  # dead for the episode: nothing of it enters an observation
            if bat is None or not fresh(bat[0]):
                return f"no fresh battery from {r}"
            if bat[1] <= 0.0 and bat[0] >= self.since:
                self.dead.add(i)  # an empty battery: dead, as in the arena, for good
                continue
            if odom is None or not fresh(odom.stamp):
                return f"no fresh odom from {r}"
        ent = self.entities
        if ent is None or ent.stamp < self.since or now - ent.stamp > max_age:
            return f"no fresh {bc.WORLD_ENTITIES}"
        return None

    def world_state(self):
        """The world state of the latest inputs."""
        from sim.bridge_world import WorldState

        ent = self.entities
        bat = np.array(
            [0.0 if i in self.dead else b[1] for i, b in enumerate(self.battery)], dtype=np.float64
        )
        boxes = self.boxes
        if boxes is None:
            # obstacles 'world': a snapshot without obstacle markers is a map without obstacles
            boxes = ent.boxes if ent.boxes is not None else np.zeros((0, 4))
        station = ent.station if ent.station is not None else self.observer.env.station
        return WorldState(
            pos=np.array(
                [(0.0, 0.0) if o is None else (o.x, o.y) for o in self.odom], dtype=np.float64
            ),
            battery=bat,
            alive=bat > 0.0,
            targets=ent.targets,
            known=ent.known,
            rescued=ent.rescued,
            station=station,
            boxes=boxes,
        )

    def tick(self) -> None:
        """One step: publish every robot's observation of the latest world state."""
        if not self.active or self.step >= self.limit:
            return
        now = self.now()
        why = self.missing_input(now)
        if why is not None:
            self.held[why] += 1
            self.log.warn(
                f"obs_bridge: episode {self.episode} step {self.step} not published: {why} "
                f"({sum(self.held.values())} steps held so far)",
                throttle_duration_sec=2.0,
            )
            return
        obs, avail = self.observer.observe(self.world_state())
        for i in self.publish_for:
            self.pub_obs[i].publish(tc.encode_obs(self.episode, self.step, False, obs[i], avail[i]))
        self.step += 1
        self.published += 1
        live = [o.stamp for i, o in enumerate(self.odom) if o is not None and i not in self.dead]
        self.ages.append((now - min(live, default=now), now - self.entities.stamp))

    def destroy_node(self) -> None:
        self.node.destroy_node()


def main(argv=None) -> int:
    """``obs_bridge`` executable."""
    return main_for("obs_bridge", __doc__.splitlines()[0], PARAMS, ObsBridge, argv)


if __name__ == "__main__":
    raise SystemExit(main())

"""agent_node's lifecycle (managed node) transitions: what each state holds and does.

- unconfigured: no policy; nothing subscribed but ``/arena/episode``; ``/diagnostics`` only.
- configure: the policy from the ``checkpoint`` file (one the robot cannot act from fails the
  transition: the node stays unconfigured, or exits with ``autostart``), else the trainer's
  latched policy topics are subscribed and the policy arrives with them.
- inactive: the policy is held (and hot-swapped) but nothing is published on ``action``,
  ``needs`` or ``cmd_vel`` and ``obs`` is not read, so an arena sees the robot as absent.
- activate: the node reads ``obs`` once it has a policy and acts, on a fresh (episode, step)
  clock (the steps it ignored while inactive are not counted lost).
- deactivate: one zero Twist on ``cmd_vel`` (the robot stops), ``obs`` unsubscribed.
- cleanup: the policy and its subscriptions are released. shutdown (also at exit): the robot is
  stopped if it was acting, everything released. error (a transition raised): the same, back
  to unconfigured.

:class:`AgentLifecycle` is a mixin of ``AgentNode`` (it uses the node's publishers, policy and
health); transitions arrive through rclpy's ``<node>/change_state`` service or, with
``autostart``, from the node itself at start-up.
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.lifecycle import ManagedEntity, TransitionCallbackReturn

from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import qos
from ivrl_ros.nodes.agent_policy import AgentPolicy

#: the transitions (labels) each primary state has (lifecycle_msgs' state machine)
ALLOWED = {
    "unconfigured": ("configure", "shutdown"),
    "inactive": ("activate", "cleanup", "shutdown"),
    "active": ("deactivate", "shutdown"),
}

#: lifecycle_msgs/Transition ids of the transitions a client requests
LABELS = {1: "configure", 2: "cleanup", 3: "activate", 4: "deactivate"} | dict.fromkeys(
    (5, 6, 7), "shutdown"
)


class AgentLifecycle(ManagedEntity):
    """The transitions of ``AgentNode`` (registered as the lifecycle node's managed entity)."""

    def start_lifecycle(self, autostart: bool) -> None:
        """Register the transitions; with ``autostart`` configure and activate now (a policy
        file the robot cannot act from then exits, as a configuration error)."""
        node = self.node
        node.add_managed_entity(self)
        self.guard_change_state()
        if not autostart:
            self.log.info(
                f"{self.robot}: unconfigured (autostart false); waiting for lifecycle "
                f"transitions on {node.get_fully_qualified_name()}/change_state"
            )
            return
        if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            raise SystemExit(self.configure_error or f"agent: {self.robot}: configure failed")
        node.trigger_activate()

    def guard_change_state(self) -> None:
        """Make ``<node>/change_state`` refuse a transition the current state does not have
        (rclpy's service raises on one, which would take the node down) with one log line."""
        for srv in self.node.services:
            if not srv.srv_name.endswith("/change_state"):
                continue
            inner = srv.callback

            def change_state(request, response, inner=inner):
                try:
                    return inner(request, response)
                except Exception:  # rclpy's RCLError: no such transition from here
                    t = request.transition
                    name = t.label or f"{LABELS.get(t.id, 'unknown')} (id {t.id})"
                    allowed = ", ".join(ALLOWED.get(self.state, ())) or "none"
                    self.log.error(
                        f"{self.robot}: rejected lifecycle transition {name} in state "
                        f"{self.state} (allowed: {allowed})"
                    )
                    response.success = False
                    return response

            srv.callback = change_state

    def _run(self, name: str, fn: Callable[[], bool]) -> TransitionCallbackReturn:
        """Run transition ``name``: SUCCESS or FAILURE as ``fn`` says; an unexpected error is
        logged (rclpy would swallow it) and returns ERROR, which leads to ``on_error``."""
        try:
            ok = fn()
        except Exception as e:
            self.log.error(f"{self.robot}: {name} failed ({type(e).__name__}: {e})")
            return TransitionCallbackReturn.ERROR
        return TransitionCallbackReturn.SUCCESS if ok else TransitionCallbackReturn.FAILURE

    # -- rclpy's callbacks (``state`` is the state the transition starts from) ------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        """Load the policy."""
        return self._run("configure", self.configure)

    def on_activate(self, state) -> TransitionCallbackReturn:
        """Start acting."""
        return self._run("activate", self.activate)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        """Stop the robot and stop acting."""
        return self._run("deactivate", self.deactivate)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        """Release the policy."""
        return self._run("cleanup", lambda: self.release("unconfigured"))

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        """Stop the robot if it was acting, release everything."""
        return self._run("shutdown", lambda: self.release("finalized"))

    def on_error(self, state) -> TransitionCallbackReturn:
        """After a transition raised: stop the robot if acting, release, to unconfigured."""
        return self._run("error recovery", lambda: self.release("unconfigured"))

    # -- the transitions -----------------------------------------------------------------------
    def configure(self) -> bool:
        """Load the policy: the ``checkpoint`` file, else wait for the trainer's latched one."""
        p, g = self.p, self.g
        self.policy = policy = AgentPolicy(
            self.robot,
            self.log,
            self.key,
            p["backend"],
            int(p["agent_index"]),
            bool(p["accept_older_weights"]),
            self.on_policy,
        )
        if p["checkpoint"]:
            try:
                (policy.from_onnx_file if self.onnx else policy.from_checkpoint)(p["checkpoint"])
            except SystemExit as e:  # logged by AgentPolicy; exiting is autostart's decision
                self.configure_error, self.policy = str(e), None
                return False
        from std_msgs.msg import String, UInt8MultiArray

        sub = lambda t, topic, cb: self.node.create_subscription(t, topic, cb, qos.LATCHED_QOS)
        if self.onnx:
            self.weights_topic = tc.TRAINER_POLICY_ONNX
            self.sub_weights = sub(
                UInt8MultiArray, self.weights_topic, g("ONNX policy callback", policy.on_onnx)
            )
            self.policy_subs = [self.sub_weights]
            wanted = tc.TRAINER_POLICY_ONNX
        else:
            self.weights_topic = tc.TRAINER_WEIGHTS
            spec = sub(String, tc.TRAINER_ACTOR_SPEC, g("actor spec callback", policy.on_spec))
            self.sub_weights = sub(
                UInt8MultiArray, self.weights_topic, g("weights callback", policy.on_weights)
            )
            self.policy_subs = [spec, self.sub_weights]
            wanted = f"{tc.TRAINER_ACTOR_SPEC} and {tc.TRAINER_WEIGHTS}"
        if policy.actor is None:
            self.log.info(f"{self.robot}: no checkpoint; waiting for {wanted}")
        self.state = "inactive"
        return True

    def activate(self) -> bool:
        """Start acting: read observations (once there is a policy) on a fresh clock."""
        self.active, self.state = True, "active"
        self.last, self.answer, self.dead = (-1, -1), None, False
        if self.policy.actor is not None:
            self.h = self.zero_hidden()
        self.health.disarm()  # armed by the first observation
        self.maybe_join()
        return True

    def deactivate(self) -> bool:
        """Stop the robot (one zero Twist) and stop reading observations."""
        self.stop_acting()
        self.state = "inactive"
        self.log.info(f"{self.robot}: inactive; robot stopped (zero cmd_vel)")
        return True

    def release(self, state: str) -> bool:
        """Stop acting (if active), drop the policy and its subscriptions; now in ``state``."""
        if self.active:
            self.stop_acting()
        for sub in self.policy_subs:
            self.node.destroy_subscription(sub)
        self.policy_subs, self.sub_weights = [], None
        self.policy, self.h, self.answer = None, None, None
        self.state = state
        return True

    def stop_acting(self) -> None:
        """Leave the team: no observation reader, one zero Twist, the watchdog disarmed."""
        self.active = False
        if self.join_timer is not None:
            self.node.destroy_timer(self.join_timer)
            self.join_timer = None
        if self.sub_obs is not None:
            self.node.destroy_subscription(self.sub_obs)
            self.sub_obs = None
        self.stop_robot()
        self.health.disarm()

    def stop_robot(self) -> None:
        """Publish a zero Twist on ``cmd_vel`` (counted)."""
        self.pub_cmd.publish(self.Twist())
        self.health.zero_twists += 1

    def close(self) -> None:
        """At exit: the shutdown transition (a robot that was acting is stopped), with a short
        wait for the readers of ``cmd_vel`` to acknowledge that zero Twist."""
        from rclpy.duration import Duration

        if self.state == "finalized":
            return
        was_active = self.active
        try:
            self.node.trigger_shutdown()
        except Exception as e:  # not from a primary state: stop the robot all the same
            self.log.error(f"{self.robot}: shutdown transition at exit failed: {e}")
            self.stop_robot()
        if was_active:
            self.pub_cmd.wait_for_all_acked(Duration(seconds=0.5))

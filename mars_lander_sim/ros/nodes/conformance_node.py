"""`gnc_conformance EXECUTABLE [ARGS]`: play the scripted scenarios against a GNC executable.

Starts the GNC as a subprocess on an isolated ROS domain (localhost discovery), then in lockstep
per step publishes /clock, the step's /lander/phase events and one /lander/imu, and waits for the
/gnc/thrust_cmd reply. Judging and report: `mars_lander_gnc.conformance`. Exit 0 if the GNC
conforms, 1 with a line per violation kind if not, 2 if the check could not run.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

from mars_lander_gnc import conformance as cf
from mars_lander_gnc.errors import GncError
from mars_lander_gnc.law import load_gnc_config

QOS_DEPTH = 100
#: wall s between sends of the check's first Imu while no reply answered it (as dynamics_node.RESEND_S)
RESEND_S = 0.2


class _Driver:
    """The checker's ROS side: publishers, the reply subscription, and the lockstep loop."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from builtin_interfaces.msg import Time
        from mars_lander_msgs.msg import PhaseEvent, ThrusterCommand
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu

        self.rclpy, self.Time, self.Clock, self.Imu, self.PhaseEvent = rclpy, Time, Clock, Imu, PhaseEvent
        rclpy.init(domain_id=domain)
        self.node = rclpy.create_node("gnc_conformance")
        pub_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        sub_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
        self.clock_pub = self.node.create_publisher(Clock, "/clock", pub_qos)
        self.phase_pub = self.node.create_publisher(PhaseEvent, "/lander/phase", pub_qos)
        self.imu_pub = self.node.create_publisher(Imu, "/lander/imu", pub_qos)
        self.node.create_subscription(ThrusterCommand, "/gnc/thrust_cmd", self._on_cmd, sub_qos)
        self.sent: dict[int, float] = {}
        self.resent: set[int] = set()
        self.current: cf.StepResult | None = None
        self.all_replies: list[cf.Reply] = []

    def _on_cmd(self, msg: object) -> None:
        stamp = msg.header.stamp.sec * cf.NS_PER_S + msg.header.stamp.nanosec  # type: ignore[attr-defined]
        lat = time.perf_counter() - self.sent.get(stamp, time.perf_counter())
        r = cf.Reply(stamp, int(msg.sequence), tuple(float(f) for f in msg.thrust), lat)  # type: ignore[attr-defined]
        self.all_replies.append(r)
        if self.current is not None and not (stamp in self.resent and any(
                q.stamp_ns == stamp for q in self.current.replies)):
            self.current.replies.append(r)  # a resent Imu's first answer counts, as in dynamics_node

    def _stamp(self, t_ns: int) -> object:
        return self.Time(sec=t_ns // cf.NS_PER_S, nanosec=t_ns % cf.NS_PER_S)

    def wait_for_gnc(self, proc: object, timeout_s: float) -> bool:
        """True once the GNC subscribes to Imu and phase and publishes commands."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end and proc.poll() is None:  # type: ignore[attr-defined]
            if (self.imu_pub.get_subscription_count() and self.phase_pub.get_subscription_count()
                    and self.node.count_publishers("/gnc/thrust_cmd")):
                return True
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
        return False

    def play(self, sc: cf.Scenario, timeout_s: float, proc: object) -> list[cf.StepResult]:
        """Publish each step and wait for the reply stamped as its Imu (or `timeout_s`)."""
        results: list[cf.StepResult] = []
        misses = 0
        for st in sc.steps:
            res = cf.StepResult(st)
            self.current = res
            results.append(res)
            stamp = self._stamp(st.t_ns)
            self.clock_pub.publish(self.Clock(clock=stamp))
            for code, t_ev in st.events:
                ev = self.PhaseEvent(event=code, description=f"conformance {sc.name}")
                ev.header.stamp, ev.header.frame_id = self._stamp(t_ev), "world"
                self.phase_pub.publish(ev)
            if st.events:
                time.sleep(0.005)  # let the event land before the Imu of the same stamp (docs/icd.md)
            imu = self.Imu()
            imu.header.stamp, imu.header.frame_id = stamp, "base_link"
            o, w = imu.orientation, imu.angular_velocity
            o.x, o.y, o.z, o.w = st.quat
            w.x, w.y, w.z = st.omega
            self.sent[st.t_ns] = time.perf_counter()
            self.imu_pub.publish(imu)
            first = not self.all_replies and not self.resent  # the check's first Imu (docs/icd.md 9)
            end = time.monotonic() + timeout_s
            next_send = time.monotonic() + RESEND_S
            while time.monotonic() < end and not any(r.stamp_ns == st.t_ns for r in res.replies):
                if first and time.monotonic() >= next_send:
                    # DDS matches each side on its own: the GNC's reader may not have matched ours
                    # when the first Imu went out. Send it again, latency from the copy sent last.
                    self.resent.add(st.t_ns)
                    self.sent[st.t_ns] = time.perf_counter()
                    self.imu_pub.publish(imu)
                    next_send = time.monotonic() + RESEND_S
                self.rclpy.spin_once(self.node, timeout_sec=0.01)
            misses = 0 if any(r.stamp_ns == st.t_ns for r in res.replies) else misses + 1
            if misses >= 2 or proc.poll() is not None:  # type: ignore[attr-defined]
                break  # a silent GNC: judged as 'no reply' without waiting out every step
        self.current = None
        return results

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def run_check(args: argparse.Namespace) -> int:
    """Run every scenario against `args.executable`; print the report; 0 pass, 1 fail."""
    cmd = cf.resolve_command(args.executable, list(args.gnc_args))
    domain = cf.pick_domain(args.domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="gnc_conformance_log_"))
    log = args.log or tempfile.mkstemp(prefix="gnc_conformance_", suffix=".log")[1]
    gains = load_gnc_config()
    scenarios = cf.build_scenarios(rate_hz=args.rate, window_s=gains.window_s, full_window=not args.quick)
    name = os.path.basename(args.executable)
    proc = cf.start_gnc(cmd, domain, log)
    driver = _Driver(domain)
    try:
        if not driver.wait_for_gnc(proc, args.startup_timeout):
            code = proc.poll()
            why = f"exited with code {code}" if code is not None else f"did not appear within {args.startup_timeout} s"
            print(f"FAIL {name}: 1 violations\n  no reply: the GNC {why} (no /lander/imu subscriber or "
                  f"/gnc/thrust_cmd publisher)\n{cf.log_tail(log)}")
            return 1
        time.sleep(0.3)  # matched both ways: let discovery settle before the first sample
        results: dict[str, list[cf.StepResult]] = {}
        violations: list[cf.Violation] = []
        for sc in scenarios:
            results[sc.name] = driver.play(sc, args.timeout, proc)
            violations += cf.judge(sc, results[sc.name], gains, args.late)
            if proc.poll() is not None:
                violations.append(cf.Violation("no reply", sc.name, f"the GNC process exited with code {proc.returncode}"))
                break
        violations += cf.check_sequence(driver.all_replies)
        print(cf.report(name, scenarios, results, violations))
        if violations:
            print(f"  GNC output ({log}):\n{cf.log_tail(log)}")
        return 1 if violations else 0
    finally:
        driver.close()
        cf.stop_gnc(proc)


def main(argv: list[str] | None = None) -> int:
    """Entry point of `gnc_conformance`."""
    parser = argparse.ArgumentParser(prog="gnc_conformance", description=__doc__.splitlines()[0])
    cf.add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run_check(args)
    except GncError as err:
        print(f"gnc_conformance: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())

"""The controller node: the control PC's 400 Hz law on board data (ROS shell of umis_control.control).

    ros2 run umis controller --ros-args -p law:=computed_torque -p gains:=hand_tuned

A cycle starts when every board's report for the same instant has arrived (the EtherCAT
frame: all axes at once), never from the plant's true state. It takes the reference sample
of that instant from the trajectory node's stream (holding when there is none), computes
the law, publishes the command first, then what it measured, its tracking error and the
measured tool pose. Board data older than ``max_data_age`` or a board in fault
(/diagnostics) stops the move and holds; the status topic says why.
In lockstep the trajectory node is a participant of every cycle: it sends, for every
instant, a sample or an empty "no move" message (4 cycles ahead), and a cycle waits until
the stream has covered its instant, for as long as the trajectory node is alive (on the
graph: umis_msgs_py.liveness; it may plan a goal for seconds of wall time meanwhile). So a
move starts at the same cycle whatever the machine's load, and runs are repeatable. A board
whose process has left the graph is *lost*: the cycle runs without it and the move stops
naming it; a trajectory node that has left stops the move it was streaming.
"""
from __future__ import annotations

import json
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from umis_control.control.plausibility import EncoderCheck
from umis_control.control import FRICTION_COMPENSATIONS, ReferenceSample, Supervisor, build_law
from umis_control.model import DescriptionError, forward_kinematics, gravity_torque, load_description
from umis_control.control.supervisor import Tolerances
from umis_control.model.payload import with_payload
from umis_control.model.robot import RobotModel
from umis_msgs_py import topics
from umis_msgs_py.liveness import CHECK_PERIOD
from umis_msgs_py.params import StartupError, declare
from umis_msgs_py.runner import spin_node

LAWS = ('computed_torque', 'computed_torque_pid', 'independent_pid')
GAINS = ('hand_tuned', 'natural_frequency', 'response_time')


class ControllerNode(Node):
    def __init__(self, **kwargs):
        super().__init__('controller', namespace='/umis', **kwargs)
        config = declare(self, 'config', '', 'robot description YAML (empty: the shipped UMIS file)')
        self.law_name = declare(self, 'law', 'computed_torque', f'control law: {", ".join(LAWS)}')
        self.gains_name = declare(self, 'gains', 'hand_tuned', f'PD gains: {", ".join(GAINS)} (config control section)')
        friction = declare(self, 'friction_compensation', 'coulomb',
                           f'friction term F of the law: {", ".join(FRICTION_COMPENSATIONS)}')
        friction_velocity = declare(self, 'friction_velocity', 'desired',
                                    "velocity whose sign F uses: 'desired' or 'measured'")
        self.mode = declare(self, 'mode', 'lockstep', "'lockstep' (wait for due reference samples) or 'realtime'")
        max_age = declare(self, 'max_data_age', 0.0, 'sim seconds; older board data stops a move (0: from the config)')
        payload = declare(self, 'payload_mass', 0.0, 'kg at the tool point, known to the model (the law)')
        if self.law_name not in LAWS:
            raise StartupError(f'parameter law: expected one of {LAWS}, got {self.law_name!r}')
        if self.gains_name not in GAINS:
            raise StartupError(f'parameter gains: expected one of {GAINS}, got {self.gains_name!r}')
        if self.mode not in ('lockstep', 'realtime'):
            raise StartupError(f"parameter mode: expected 'lockstep' or 'realtime', got {self.mode!r}")
        try:
            description = load_description(config or None)
            self.model = RobotModel.from_description(with_payload(description, payload))
        except (DescriptionError, ValueError) as exc:
            raise StartupError(str(exc)) from None
        self.tolerances = Tolerances.from_settings(description.control)
        self.dof = self.model.dof
        self.joint_names = description.joint_names
        self.period = 1.0 / description.control.rate
        self.period_ns = int(round(self.period * 1e9))
        self.max_data_age = max_age or description.control.max_data_age
        self.law_options = (friction, friction_velocity)
        q0 = np.array(description.pose(description.poses[0][0])) if description.poses \
            else 0.5 * (self.model.lower_limits + self.model.upper_limits)
        try:   # validate names now: bad parameters fail at start-up, not at the first cycle
            warm = build_law(self.model, self.law_name, self.gains_name, self.period, friction,
                             friction_velocity, q_start=q0)
        except (ValueError, KeyError) as exc:
            raise StartupError(str(exc)) from None
        # warm up (compiled kernels load on their first call): the first real cycle is on time,
        # which real-time mode's 10 ms watchdog needs
        zero = np.zeros(self.model.dof)
        warm.torque(q0, zero, q0, zero, zero)
        forward_kinematics(self.model, q0)
        gravity_torque(self.model, q0)
        self.encoder_check = EncoderCheck(
            self.model.velocity_limits, self.period,
            [2 * np.pi / j.drive.encoder_counts_per_rev for j in description.joints])
        self.supervisor = None                  # built on the first complete set of reports
        self.stream_covered_ns = -1             # the reference stream's latest instant
        self.stream_alive = False               # lockstep waits for the stream once it has spoken
        self.reports = {}                       # stamp ns -> {axis: (q, qd)}
        self.last_report = {}                   # axis -> (stamp ns, q, qd)
        self.references = {}                    # stamp ns -> ReferenceSample
        self.active_end_ns = -1                 # end of the streaming move (ns), -1: none
        self.faults = {}                        # axis -> reason, from /diagnostics
        self.pending = None                     # stamp ns of a cycle waiting for the reference stream
        self.lost_boards = {}                   # axis -> why (left the graph)
        self.last_cycle_ns = -1
        self.cycles = 0
        self.compute_times = []

        self.cmd = JointState(name=list(self.joint_names))
        self.measured = JointState(name=list(self.joint_names))
        self.error_msg = JointState(name=list(self.joint_names))
        self.tool_msg = PoseStamped()
        self.tool_msg.header.frame_id = topics.BASE_FRAME
        self.pub_cmd = self.create_publisher(JointState, topics.EFFORT_COMMAND, topics.CONTROL_QOS)
        self.pub_measured = self.create_publisher(JointState, topics.CONTROLLER_JOINT_STATES, topics.OBSERVED_QOS)
        self.pub_error = self.create_publisher(JointState, topics.CONTROLLER_TRACKING_ERROR, topics.OBSERVED_QOS)
        self.pub_tool = self.create_publisher(PoseStamped, topics.CONTROLLER_TOOL_POSE, topics.OBSERVED_QOS)
        self.pub_status = self.create_publisher(DiagnosticArray, topics.CONTROLLER_STATUS, topics.STATUS_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
        self.board_names = {f'umis/joint_board_{a}': a for a in range(1, self.dof + 1)}
        for axis in range(1, self.dof + 1):
            self.create_subscription(JointState, topics.board_state_topic(axis),
                                     lambda m, a=axis: self.on_report(a, m), topics.CONTROL_QOS)
        self.create_subscription(JointState, topics.BOARDS_STATE, self.on_bus_report, topics.CONTROL_QOS)
        self.create_subscription(JointTrajectory, topics.REFERENCE, self.on_reference, topics.REFERENCE_QOS)
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self.on_diagnostics, topics.DIAGNOSTICS_QOS)
        self.create_timer(CHECK_PERIOD, self.check_liveness)
        self.get_logger().info(f'{self.law_name} ({self.gains_name} gains, friction '
                               f'compensation {friction}) at {description.control.rate:g} Hz')

    # --- inputs ------------------------------------------------------------------------
    def on_report(self, axis: int, msg: JointState):
        if len(msg.position) != 1 or len(msg.velocity) != 1:
            self.get_logger().warn(f'joint_board_{axis}/state: expected one position and one '
                                   f'velocity, got {len(msg.position)}, {len(msg.velocity)}; ignored',
                                   throttle_duration_sec=1.0)
            return
        t = topics.stamp_to_ns(msg.header.stamp)
        if t <= self.last_cycle_ns:
            self._answer_again(t)
            return
        if self._complete(self._take_reports(t, [(axis, msg.position[0], msg.velocity[0])])):
            self.try_cycle(t)
        else:
            self.check_stale()

    def _take_reports(self, t: int, reports) -> dict:
        """Store (axis, q, qd) reports of instant t; the instant's reports so far."""
        entry = self.reports.setdefault(t, {})
        for axis, q, qd in reports:
            self.last_report[axis] = (t, float(q), float(qd))
            entry[axis] = (float(q), float(qd))
        return entry

    def _answer_again(self, t: int):
        """A report of the last cycle came again (the plant resent its frame: a message was
        lost): send the same command again; the boards take a command once per instant."""
        if t == self.last_cycle_ns:
            self.pub_cmd.publish(self.cmd)

    def _complete(self, entry: dict) -> bool:
        """Every board's report of the instant is in (a lost board is not waited for)."""
        return all(a in entry or a in self.lost_boards for a in range(1, self.dof + 1))

    def on_bus_report(self, msg: JointState):
        """All boards' reports in one frame (joint_boards/state), in the description's order."""
        if list(msg.name) != self.joint_names or len(msg.position) != self.dof or len(msg.velocity) != self.dof:
            self.get_logger().warn(f'joint_boards/state: expected positions and velocities of '
                                   f'{self.joint_names}; got {list(msg.name)}; ignored',
                                   throttle_duration_sec=1.0)
            return
        t = topics.stamp_to_ns(msg.header.stamp)
        if t <= self.last_cycle_ns:
            self._answer_again(t)
            return
        self._take_reports(t, [(axis, q, qd) for axis, (q, qd)
                               in enumerate(zip(msg.position, msg.velocity), start=1)])
        self.try_cycle(t)

    def on_reference(self, msg: JointTrajectory):
        t = topics.stamp_to_ns(msg.header.stamp)
        if not msg.points:                     # "no move at t": the stream covers t
            self._covered(t)
            return
        if len(msg.points) != 2 or list(msg.joint_names) != self.joint_names:
            self.get_logger().warn('reference: expected 2 points (sample, end) for joints '
                                   f'{self.joint_names}; ignored', throttle_duration_sec=1.0)
            return
        p, end = msg.points
        if not (len(p.positions) == len(p.velocities) == len(p.accelerations) == self.dof):
            self.get_logger().warn('reference: positions, velocities, accelerations must have '
                                   f'{self.dof} values each; ignored', throttle_duration_sec=1.0)
            return
        t = topics.stamp_to_ns(msg.header.stamp)
        start = t - int(round(topics.duration_to_s(p.time_from_start) * 1e9))
        end_ns = start + int(round(topics.duration_to_s(end.time_from_start) * 1e9))
        if t <= self.last_cycle_ns:
            return
        sample = ReferenceSample(t * 1e-9, np.array(p.positions), np.array(p.velocities),
                                 np.array(p.accelerations), end_ns * 1e-9, str(start))
        if not all(np.isfinite(x).all() for x in (sample.q, sample.qd, sample.qdd)):
            self.get_logger().warn('reference: non-finite values; ignored', throttle_duration_sec=1.0)
            return
        self.references[t] = sample
        self._covered(t)

    def _covered(self, t: int):
        self.stream_covered_ns = max(self.stream_covered_ns, t)
        self.stream_alive = True
        if self.pending is not None and self.pending <= t:
            self.try_cycle(self.pending)
            self._run_ready()

    def _run_ready(self):
        """Complete report sets that arrived while an older cycle waited, in order."""
        for t in sorted(k for k, e in self.reports.items() if self._complete(e) and k > self.last_cycle_ns):
            if self.pending is not None:
                return
            self.try_cycle(t)

    def on_diagnostics(self, msg: DiagnosticArray):
        for st in msg.status:
            axis = self.board_names.get(st.name)
            if axis is None:
                continue
            if topics.level_of(st) >= topics.LEVEL_ERROR:
                self.faults[axis] = st.message or 'fault'
            else:
                self.faults.pop(axis, None)

    # --- the cycle ---------------------------------------------------------------------
    def reference_due(self, t: int) -> bool:
        """A sample for t is expected: a move is streaming and t is inside it."""
        return self.active_end_ns >= t

    def try_cycle(self, t: int):
        if self.pending is not None and self.pending < t:
            return                  # an older cycle waits for the stream: this one runs after it
        waiting = self.mode == 'lockstep' and (
            (self.stream_alive and self.stream_covered_ns < t)       # the stream has not reached t
            or (t not in self.references and self.reference_due(t)
                and self.supervisor is not None and self.supervisor.mode == 'tracking'))
        if waiting:
            self.pending = t
            return
        self.pending = None
        self.run_cycle(t)

    def check_liveness(self):
        """Waits last as long as the peer is alive (on the graph): this decides, not a timeout."""
        self._check_boards()
        if self.pending is None or self.count_publishers(topics.REFERENCE) > 0:
            return
        t = self.pending
        self.pending = None
        self.stream_alive = False          # no more waiting until the stream speaks again
        if self.reference_due(t) and self.supervisor is not None and self.supervisor.mode == 'tracking':
            self.get_logger().error(f't = {t * 1e-9:.4f} s: the trajectory node left the graph '
                                    'mid-move (process ended): stopping the move, holding')
            self.active_end_ns = -1
            self.run_cycle(t, 'reference stream lost: the trajectory node left the graph')
        else:
            self.get_logger().warn(f't = {t * 1e-9:.4f} s: the trajectory node left the graph; '
                                   'holding without a reference stream')
            self.run_cycle(t)
        self._run_ready()

    def _check_all_boards_gone(self):
        """No report is awaited; if every board has left (the bus process ended), say so."""
        if self.supervisor is None or len(self.lost_boards) == self.dof:
            return
        if self.count_publishers(topics.BOARDS_STATE) > 0 or any(
                self.count_publishers(topics.board_state_topic(a)) > 0 for a in range(1, self.dof + 1)):
            return
        for a in range(1, self.dof + 1):
            self.lost_boards.setdefault(a, 'left the graph (process ended)')
        reason = 'every joint board lost: left the graph (joint_board_1..%d)' % self.dof
        self.get_logger().error(f'{reason}: no data, no command; the boards brake on their own')
        self.active_end_ns = -1
        result = self.supervisor.stop(reason)
        if result:
            self.report(result, self.last_cycle_ns)

    def _check_boards(self):
        """A board whose reports are awaited and whose process has left the graph is lost."""
        waiting = [t for t, e in self.reports.items() if t > self.last_cycle_ns and not self._complete(e)]
        if not waiting:
            self._check_all_boards_gone()
            return
        entry = self.reports[min(waiting)]
        missing = [a for a in range(1, self.dof + 1) if a not in entry and a not in self.lost_boards]
        bus = self.count_publishers(topics.BOARDS_STATE) > 0
        gone = [a for a in missing if not bus and self.count_publishers(topics.board_state_topic(a)) == 0]
        if not gone:
            return
        for a in gone:
            self.lost_boards[a] = 'left the graph (process ended)'
        names = ', '.join(f'joint_board_{a}' for a in gone)
        self.get_logger().error(f'{names} left the graph (process ended): cycles run without '
                                f'{"it" if len(gone) == 1 else "them"}; the move stops')
        self._run_ready()

    def check_stale(self):
        """Run the oldest incomplete cycle once a newer one shows its data is too old."""
        if not self.reports:
            return
        newest = max(self.reports)
        oldest = min(self.reports)
        if newest - oldest > int(self.max_data_age * 1e9) and len(self.reports[oldest]) < self.dof:
            self.run_cycle(oldest)

    def run_cycle(self, t: int, problem: str = ''):
        self.pending = None
        data = self.reports.pop(t, {})
        for old in [k for k in self.reports if k < t]:
            del self.reports[old]
        q = np.empty(self.dof)
        qd = np.empty(self.dof)
        stale = []
        for axis in range(1, self.dof + 1):
            if axis in data:
                q[axis - 1], qd[axis - 1] = data[axis]
            elif axis in self.last_report:
                stamp, q[axis - 1], qd[axis - 1] = self.last_report[axis]
                age = (t - stamp) * 1e-9
                if age > self.max_data_age and axis not in self.lost_boards:
                    stale.append(f'joint_board_{axis} data {age:.4f} s old (max {self.max_data_age:g} s)')
            else:
                return                   # never heard of this board: nothing to control yet
        q, qd, implausible = self.encoder_check.filter(q, qd)
        if implausible:
            self.get_logger().warn(
                f't = {t * 1e-9:.4f} s: implausible sample from '
                f'{", ".join(f"joint_board_{a}" for a in implausible)} (encoder glitch?): not used, '
                'extrapolated from the last good one', throttle_duration_sec=1.0)
        if self.supervisor is None:
            law = build_law(self.model, self.law_name, self.gains_name, self.period,
                            *self.law_options, q_start=q)
            self.supervisor = Supervisor(law, lambda x: gravity_torque(self.model, x), self.tolerances,
                                         lambda x: forward_kinematics(self.model, x)[-1][:3, 3])
        problems = [problem] if problem else []
        problems += [f'joint_board_{a} lost: {why}' for a, why in sorted(self.lost_boards.items())]
        problems += stale
        problems += [f'joint_board_{a} encoder implausible for {self.encoder_check.max_implausible} '
                     'cycles in a row' for a in self.encoder_check.failing()]
        problems += [f'joint_board_{a} in fault: {r}' for a, r in sorted(self.faults.items())]
        reference = self.references.pop(t, None)
        for old in [k for k in self.references if k < t]:
            del self.references[old]
        if reference is not None and reference.move_id == self.supervisor.aborted_move:
            reference = None                     # what was streamed of a move aborted here
        if reference is not None:
            self.active_end_ns = int(round(reference.end_time * 1e9))
        started = time.perf_counter()
        result = self.supervisor.cycle(t * 1e-9, q, qd, reference, '; '.join(problems))
        self.compute_times.append(time.perf_counter() - started)
        if len(self.compute_times) > 100000:
            del self.compute_times[:50000]
        self.last_cycle_ns = t
        self.cycles += 1
        stamp = self.cmd.header.stamp
        topics.set_stamp(stamp, t)
        self.cmd.effort = result.effort.tolist()
        self.pub_cmd.publish(self.cmd)
        if result.mode != 'tracking':
            self.active_end_ns = -1 if result.event or result.mode == 'stopped' else self.active_end_ns
        self.measured.header.stamp = stamp
        self.measured.position = q.tolist()
        self.measured.velocity = qd.tolist()
        self.measured.effort = self.cmd.effort
        self.pub_measured.publish(self.measured)
        self.error_msg.header.stamp = stamp
        self.error_msg.position = result.error.tolist()
        self.error_msg.velocity = result.error_rate.tolist()
        self.pub_error.publish(self.error_msg)
        self.tool_msg.header.stamp = stamp
        topics.set_pose(self.tool_msg.pose, forward_kinematics(self.model, q)[-1])
        self.pub_tool.publish(self.tool_msg)
        if result.event:
            self.report(result, t)
        elif self.cycles % 400 == 1:
            self.report(result, t)

    def report(self, result, t: int):
        level = (DiagnosticStatus.ERROR if result.mode == 'stopped' else
                 DiagnosticStatus.WARN if result.event.startswith(('aborted', 'drifting')) else
                 DiagnosticStatus.OK)
        message = result.event or result.mode
        if result.event.startswith('stopped'):
            self.get_logger().error(f'move stopped, holding: {result.event[9:]}')
        elif result.event.startswith(('aborted', 'drifting')):
            self.get_logger().warn(f'{result.event} (move {result.move_id})')
        elif result.event:
            self.get_logger().info(f'{result.event} (move {result.move_id})')
        arr = DiagnosticArray()
        topics.set_stamp(arr.header.stamp, t)
        st = DiagnosticStatus(level=level, name='umis/controller', hardware_id='control_pc',
                              message=message)
        st.values = [KeyValue(key='mode', value=result.mode),
                     KeyValue(key='event', value=result.event),
                     KeyValue(key='move_id', value=result.move_id),
                     KeyValue(key='law', value=self.law_name),
                     KeyValue(key='gains', value=self.gains_name),
                     KeyValue(key='reason', value=self.supervisor.stop_reason),
                     KeyValue(key='implausible_samples', value=json.dumps(
                         self.encoder_check.rejected.tolist())),
                     KeyValue(key='hold_position', value=json.dumps(
                         [float(x) for x in self.supervisor.hold_position]))]
        arr.status = [st]
        self.pub_status.publish(arr)
        self.pub_diag.publish(arr)


def _log_compute_times(node: ControllerNode):
    if node.compute_times:
        ct = np.array(node.compute_times) * 1e6
        node.get_logger().info(f'{node.cycles} cycles; control law {np.median(ct):.1f} us '
                               f'median, {np.percentile(ct, 99):.1f} us p99')


def main(args=None):
    return spin_node(ControllerNode, 'controller', _log_compute_times, args)


if __name__ == '__main__':
    sys.exit(main())

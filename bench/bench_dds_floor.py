"""The floor of a lockstep cycle on this machine: the graph's hand-offs with nothing computed.

    python bench/bench_dds_floor.py [--runs 3] [--cycles 2000] [--layouts wired,bus,per-axis]
                                    [--recorder] [--no-graph]

Issue 16 asks for the whole graph at 3x real time with the recorder and the boards on the bus
(a 2.5 ms cycle in 0.83 ms of wall), and 2x with per-axis board topics. This bench times
what no change of the nodes' compute can remove: Python processes (rclpy, the EventsExecutor,
Fast DDS with the graph's own profile, a free ROS domain on localhost) that publish, per
cycle, exactly the messages of a layout, with the same types, sizes and QoS, in the same
lockstep order, and compute nothing:

- "plant": /clock, the encoder frame, the plant's joint states; then waits for the cycle's
  drive (wired: the boards are in its process, so it publishes their state and drive itself
  and waits for the controller's effort command);
- "boards" (bus, per-axis): on the frame, the boards' state (bus: one message; per-axis: one
  per joint on /umis/joint_board_<i>/state); on the effort command, the drive (one, or six);
- "controller": on the boards' state of a cycle (all six, per-axis) and the reference sample
  of that instant (streamed 4 cycles ahead): the effort command, its joint states, tracking
  error and tool pose;
- "trajectory": on /clock, the reference sample 4 cycles ahead and the desired tool pose;
- "observer" (the launcher's monitor): subscribes to what the monitor follows;
- with ``--recorder``, "recorder": a raw (undeserialised) subscription to every topic, as the
  MCAP recorder takes them, writing nothing (and not holding the graph back).

Reference, timed in the same run (interleaved): the real graph in the same layout running the
reference move (bench/bench_cycle_budget.py's run, its probe in every process of both, so
the probe's own cost is in both). Prints, medians over runs, per layout: wall per cycle and
the real-time factor of each, the floor's share of the graph's cycle, the floor's CPU per
cycle against what two cores give at the target, and the per-process budget.
"""
import argparse
import importlib.util
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
PERIOD = 0.0025
LEAD = 4                                  # the stream's lead, cycles
WARM_UP = 200                             # cycles before the timed window
LAYOUTS = {                                # the graph's options for the same layout
    'wired': dict(boards_with_plant=True),
    'bus': dict(),
    'per-axis': dict(extra_board_params={'bus': False}),
}
TARGETS = {'wired': 3.0, 'bus': 3.0, 'per-axis': 2.0}   # issue 16's real-time factors


def roles(layout: str, recorder: bool) -> tuple:
    """The floor's processes, the plant last (it waits for the others, then drives)."""
    return (('controller', 'trajectory', 'observer') + (() if layout == 'wired' else ('boards',))
            + (('recorder',) if recorder else ()) + ('plant',))


def _budget_module():
    spec = importlib.util.spec_from_file_location('bench_cycle_budget',
                                                  os.path.join(HERE, 'bench_cycle_budget.py'))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# --- the roles (each in a process of its own) --------------------------------------------
def _role(name: str, cycles: int, layout: str):
    from umis_msgs_py.liveness import use_liveness_profile
    use_liveness_profile()
    import rclpy
    from builtin_interfaces.msg import Duration
    from geometry_msgs.msg import PoseStamped
    from rclpy.experimental.events_executor import EventsExecutor
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    from umis_msgs_py import topics as T
    from umis_msgs_py.runner import init_ros
    stop = init_ros([])
    node = rclpy.create_node(f'floor_{name}', namespace='/umis')
    executor = EventsExecutor()
    executor.add_node(node)
    joints = [f'joint_{i}' for i in range(1, 7)]
    six = [0.1 * i for i in range(6)]

    def joint_state(n_values=6, named=True):
        m = JointState()
        if named:
            m.name = joints
        m.position, m.velocity, m.effort = [0.0] * n_values, [0.0] * n_values, [0.0] * n_values
        return m

    def pose():
        m = PoseStamped()
        m.header.frame_id = 'base_link'
        m.pose.orientation.w = 1.0
        return m

    state = {'command_k': -1, 'drive_k': {}, 'state_k': {}, 'reference_k': -1, 'received': 0}
    per_axis = layout == 'per-axis'
    state_topics = [T.board_state_topic(i) for i in range(1, 7)] if per_axis else [T.BOARDS_STATE]
    drive_topics = [T.board_drive_topic(i) for i in range(1, 7)] if per_axis else [T.BOARDS_DRIVE]

    def drive_message(axes):
        m = Float64MultiArray()
        m.layout.dim = [MultiArrayDimension(label='axis', size=axes, stride=6 * axes),
                        MultiArrayDimension(label='value', size=6, stride=6)]
        return m

    def board_state(axes):
        m = JointState()
        m.name = joints[:axes]
        m.position, m.velocity, m.effort = [0.0] * axes, [0.0] * axes, [0.0] * axes
        return m

    def on_drive(m):
        k = m.layout.data_offset
        state['drive_k'][k] = state['drive_k'].get(k, 0) + 1
    if name == 'plant':
        pub_clock = node.create_publisher(Clock, T.CLOCK, T.CLOCK_QOS)
        pub_frame = node.create_publisher(JointState, T.PLANT_FRAME, T.CONTROL_QOS)
        pub_js = node.create_publisher(JointState, T.PLANT_JOINT_STATES, T.OBSERVED_QOS)
        wired = layout == 'wired'
        if wired:                               # the boards' own publications, from this process
            pub_state = node.create_publisher(JointState, T.BOARDS_STATE, T.CONTROL_QOS)
            pub_drive = node.create_publisher(Float64MultiArray, T.BOARDS_DRIVE, T.CONTROL_QOS)
            node.create_subscription(JointState, T.EFFORT_COMMAND,
                                     lambda m: state.__setitem__('command_k', int(m.header.frame_id)),
                                     T.CONTROL_QOS)
        else:
            for topic in drive_topics:
                node.create_subscription(Float64MultiArray, topic, on_drive, T.CONTROL_QOS)
        clock, frame, js, boards = Clock(), joint_state(30, named=False), joint_state(), joint_state()
        drive = drive_message(6)
        # wait for the peers (each subscription and the command's publisher matched)
        deadline = time.monotonic() + 60
        expected = {T.CLOCK: 2, T.PLANT_JOINT_STATES: 1, T.PLANT_FRAME: 0 if wired else 1,
                    T.BOARDS_STATE: 1 if wired else 0}
        recorder = os.environ.get('FLOOR_RECORDER') == '1'
        while (any(node.count_subscribers(t) < n + recorder for t, n in expected.items() if n)
               or node.count_publishers(T.EFFORT_COMMAND) < 1
               or any(node.count_publishers(t) < 1 for t in ([] if wired else drive_topics))):
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline or stop.requested:
                print(json.dumps({'error': 'the peers did not match in 60 s'}), flush=True)
                return
        time.sleep(1.0)                        # the peers' own side of discovery
        peers = [int(p) for p in os.environ.get('FLOOR_PEERS', '').split(',') if p]
        t0 = None
        for k in range(WARM_UP + cycles):
            if k == WARM_UP:
                for pid in peers + [os.getpid()]:
                    os.kill(pid, signal.SIGUSR1)   # the probe's first snapshot
                t0 = time.monotonic()
            t_ns = k * 2_500_000
            T.set_stamp(clock.clock, t_ns)
            pub_clock.publish(clock)
            for m in (frame, js, boards):
                T.set_stamp(m.header.stamp, t_ns)
                m.header.frame_id = str(k)
                m.position = [0.001 * k] * len(m.position)
                m.velocity = six * (len(m.velocity) // 6)
            pub_frame.publish(frame)
            pub_js.publish(js)
            if wired:
                pub_state.publish(boards)
                while state['command_k'] < k:  # lockstep: the cycle's command, then the drive
                    executor.spin_once(timeout_sec=0.05)
                    if stop.requested:
                        return
                drive.layout.data_offset = k
                drive.data = [0.0] * 36
                pub_drive.publish(drive)
            else:
                while state['drive_k'].get(k, 0) < len(drive_topics):   # lockstep: the drives
                    executor.spin_once(timeout_sec=0.05)
                    if stop.requested:
                        return
                state['drive_k'].pop(k)
        wall = time.monotonic() - t0
        for pid in peers + [os.getpid()]:
            os.kill(pid, signal.SIGUSR1)       # the probe's last snapshot
        time.sleep(0.5)
        print(json.dumps({'cycles': cycles, 'wall': wall, 'pid': os.getpid()}), flush=True)
        return
    if name == 'controller':
        pub_cmd = node.create_publisher(JointState, T.EFFORT_COMMAND, T.CONTROL_QOS)
        pub_js = node.create_publisher(JointState, T.CONTROLLER_JOINT_STATES, T.OBSERVED_QOS)
        pub_error = node.create_publisher(JointState, T.CONTROLLER_TRACKING_ERROR, T.OBSERVED_QOS)
        pub_tool = node.create_publisher(PoseStamped, T.CONTROLLER_TOOL_POSE, T.OBSERVED_QOS)
        cmd, js, error, tool = joint_state(), joint_state(), joint_state(), pose()

        def answer():
            ready = sorted(k for k, n in state['state_k'].items()
                           if n == len(state_topics) and k <= state['reference_k'])
            for k in ready:
                del state['state_k'][k]
                for m in (cmd, js, error, tool):
                    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 2_500_000, 1_000_000_000)
                cmd.header.frame_id = str(k)
                cmd.effort = six
                pub_cmd.publish(cmd)
                js.position, js.velocity, js.effort = six, six, six
                pub_js.publish(js)
                error.position, error.velocity = six, six
                pub_error.publish(error)
                tool.pose.position.x = 0.001 * k
                pub_tool.publish(tool)

        def on_state(m):
            k = int(m.header.frame_id)
            state['state_k'][k] = state['state_k'].get(k, 0) + 1
            answer()

        def on_reference(m):
            state['reference_k'] = int(m.header.frame_id)
            answer()
        for topic in state_topics:
            node.create_subscription(JointState, topic, on_state, T.CONTROL_QOS)
        node.create_subscription(JointTrajectory, T.REFERENCE, on_reference, T.REFERENCE_QOS)
    elif name == 'trajectory':
        pub_ref = node.create_publisher(JointTrajectory, T.REFERENCE, T.REFERENCE_QOS)
        pub_tool = node.create_publisher(PoseStamped, T.REFERENCE_TOOL_POSE, T.OBSERVED_QOS)
        reference, tool = JointTrajectory(), pose()
        reference.joint_names = joints
        reference.points = [JointTrajectoryPoint(time_from_start=Duration()) for _ in range(2)]
        covered = [-1]

        def on_clock(m):
            k = T.stamp_to_ns(m.clock) // 2_500_000
            while covered[0] < k + LEAD:       # the stream covers LEAD cycles ahead
                covered[0] += 1
                reference.header.stamp.sec, reference.header.stamp.nanosec = divmod(
                    covered[0] * 2_500_000, 1_000_000_000)
                reference.header.frame_id = str(covered[0])
                for p in reference.points:
                    p.positions, p.velocities, p.accelerations = six, six, six
                pub_ref.publish(reference)
                tool.header.stamp = reference.header.stamp
                pub_tool.publish(tool)
        node.create_subscription(Clock, T.CLOCK, on_clock, T.CLOCK_QOS)
    elif name == 'boards':
        axes = 1 if per_axis else 6
        pub_states = [node.create_publisher(JointState, t, T.CONTROL_QOS) for t in state_topics]
        pub_drives = [node.create_publisher(Float64MultiArray, t, T.CONTROL_QOS) for t in drive_topics]
        states = [board_state(axes) for _ in state_topics]
        drives = [drive_message(axes) for _ in drive_topics]

        def on_frame(m):
            for pub, msg in zip(pub_states, states):
                msg.header.stamp = m.header.stamp
                msg.header.frame_id = m.header.frame_id
                msg.position, msg.velocity, msg.effort = six[:axes], six[:axes], six[:axes]
                pub.publish(msg)

        def on_command(m):
            for pub, msg in zip(pub_drives, drives):
                msg.layout.data_offset = int(m.header.frame_id)
                msg.data = [0.0] * (6 * axes)
                pub.publish(msg)
        node.create_subscription(JointState, T.PLANT_FRAME, on_frame, T.CONTROL_QOS)
        node.create_subscription(JointState, T.EFFORT_COMMAND, on_command, T.CONTROL_QOS)
    elif name == 'recorder':
        def count(m):
            state['received'] += 1
        every = [(Clock, T.CLOCK, T.CLOCK_QOS), (JointState, T.PLANT_FRAME, T.CONTROL_QOS),
                 (JointState, T.PLANT_JOINT_STATES, T.OBSERVED_QOS),
                 (JointState, T.EFFORT_COMMAND, T.CONTROL_QOS),
                 (JointState, T.CONTROLLER_JOINT_STATES, T.OBSERVED_QOS),
                 (JointState, T.CONTROLLER_TRACKING_ERROR, T.OBSERVED_QOS),
                 (PoseStamped, T.CONTROLLER_TOOL_POSE, T.OBSERVED_QOS),
                 (JointTrajectory, T.REFERENCE, T.REFERENCE_QOS),
                 (PoseStamped, T.REFERENCE_TOOL_POSE, T.OBSERVED_QOS)]
        every += [(JointState, t, T.CONTROL_QOS) for t in state_topics]
        every += [(Float64MultiArray, t, T.CONTROL_QOS) for t in drive_topics]
        for cls, topic, qos in every:
            node.create_subscription(cls, topic, count, qos, raw=True)
    elif name == 'observer':
        def count(m):
            state['received'] += 1
        node.create_subscription(Clock, T.CLOCK, count, T.CLOCK_QOS)
        for topic in (T.CONTROLLER_JOINT_STATES, T.CONTROLLER_TRACKING_ERROR, T.PLANT_JOINT_STATES):
            node.create_subscription(JointState, topic, count, T.OBSERVED_QOS)
        node.create_subscription(PoseStamped, T.REFERENCE_TOOL_POSE, count, T.OBSERVED_QOS)
    print('ready', flush=True)
    while not stop.requested:
        executor.spin_once(timeout_sec=0.05)
    node.destroy_node()
    rclpy.try_shutdown()


# --- the parent ---------------------------------------------------------------------------
TRANSPORTS = {                             # Fast DDS profile of the floor's processes
    'shm+udp': None,                       # the package's (umis_msgs_py.liveness.PROFILE)
    'udp': os.path.join(HERE, 'fastdds_udp_only.xml'),
}


def floor_once(cycles: int, folder: str, probe: str, layout: str, recorder: bool,
               transport: str = 'shm+udp') -> tuple:
    """(per-process budget rows, wall us per cycle) of one floor run."""
    from umis_msgs_py.isolation import isolated_environment
    from umis_msgs_py.liveness import PROFILE_VARIABLE
    env, lease = isolated_environment(dict(os.environ))
    if TRANSPORTS[transport]:
        env[PROFILE_VARIABLE] = TRANSPORTS[transport]
    env['UMIS_CYCLE_PROBE'] = folder
    env['FLOOR_RECORDER'] = '1' if recorder else '0'
    env['PYTHONPATH'] = os.pathsep.join([probe, os.path.dirname(HERE)]
                                        + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
    procs = {}
    try:
        for name in roles(layout, recorder):
            if name == 'plant':
                env['FLOOR_PEERS'] = ','.join(str(p.pid) for p in procs.values())
            procs[name] = subprocess.Popen([sys.executable, __file__, '--role', name, '--layouts',
                                            layout, '--cycles', str(cycles)], env=env,
                                           stdout=subprocess.PIPE, text=True)
        out, _ = procs['plant'].communicate(timeout=600)
        result = json.loads(out.strip().splitlines()[-1])
        if 'error' in result:
            raise RuntimeError(result['error'])
    finally:
        from umis_control.launcher import Graph
        Graph._end(list(procs.values()), 20.0)     # by PID: SIGINT, SIGTERM, SIGKILL
        lease.release()
    budget = _budget_module().budget
    rows = {}
    for name, p in procs.items():
        path = os.path.join(folder, f'{p.pid}.jsonl')
        with open(path) as f:
            snaps = [json.loads(line) for line in f if line.strip()]
        if len(snaps) >= 2:
            rows[name] = budget(snaps[0], snaps[-1], cycles)
    return rows, result['wall'] * 1e6 / cycles


def _report(layout, recorder, floors, graphs, runs, transport=''):
    floor = statistics.median(w for _, w in floors)
    target = TARGETS[layout]
    budget_us = PERIOD * 1e6 / target
    print(f'\n{layout}{" + recorder" if recorder else ""}{f", {transport} only" if transport == "udp" else ""}, median of {runs} runs '
          f'({os.cpu_count()} cores); issue 16\'s target {target:g}x: the cycle in {budget_us:.0f} us')
    print(f'  floor (the hand-offs, nothing computed): {floor:6.0f} us per cycle, real-time factor '
          f'{PERIOD * 1e6 / floor:.2f}')
    if graphs:
        graph = statistics.median(w for _, w in graphs)
        print(f'  the graph (reference move):              {graph:6.0f} us per cycle, real-time factor '
              f'{PERIOD * 1e6 / graph:.2f}; the floor is {floor / graph:.0%} of it')
    columns = ('publish', 'receive', 'dds threads', 'wait')
    print(f'  the floor per process, us per cycle:\n    {"process":12s}'
          + ''.join(f'{c:>12s}' for c in columns) + f'{"cpu":>10s}')
    total = 0.0
    for name in roles(layout, recorder):
        have = [rows[name] for rows, _ in floors if name in rows]
        if not have:
            continue
        cells = {c: statistics.median(r[c] for r in have) for c in columns + ('compute',)}
        cpu = cells['publish'] + cells['receive'] + cells['dds threads'] + cells['compute']
        total += cpu
        print(f'    {name:12s}' + ''.join(f'{cells[c]:12.0f}' for c in columns) + f'{cpu:10.0f}')
    cores = os.cpu_count() or 1
    print(f'    all: {total:.0f} us of CPU per cycle ({total / floor:.2f} cores busy); at the target '
          f'{cores} cores give {cores * budget_us:.0f} us per cycle: the floor takes '
          f'{total / (cores * budget_us):.0%} of it, before any compute')


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--runs', type=int, default=3)
    p.add_argument('--cycles', type=int, default=2000, help='timed cycles per floor run')
    p.add_argument('--layouts', default='wired,bus,per-axis',
                   help=f'comma-separated, of: {", ".join(LAYOUTS)}')
    p.add_argument('--recorder', action='store_true', help='a recorder-like subscriber (and the '
                   'graph with the MCAP recorder)')
    p.add_argument('--no-graph', action='store_true', help='the floor only')
    p.add_argument('--transports', default='shm+udp', help='comma-separated, of: '
                   f'{", ".join(TRANSPORTS)}: each floor run once per transport, interleaved '
                   '(the graph with its own profile)')
    p.add_argument('--role', help=argparse.SUPPRESS)
    a = p.parse_args()
    layouts = [x.strip() for x in a.layouts.split(',') if x.strip()]
    unknown = [x for x in layouts if x not in LAYOUTS]
    if unknown or not layouts:
        p.error(f'--layouts: unknown {unknown}; known: {list(LAYOUTS)}')
    if a.role:
        return _role(a.role, a.cycles, layouts[0])
    if a.runs < 1 or a.cycles < 1:
        p.error('--runs and --cycles: at least 1')
    transports = [x.strip() for x in a.transports.split(',') if x.strip()]
    if not transports or any(x not in TRANSPORTS for x in transports):
        p.error(f'--transports: of {list(TRANSPORTS)}, got {a.transports!r}')
    module = _budget_module()
    from umis_control.launcher import GraphOptions
    floors = {(x, t): [] for x in layouts for t in transports}
    graphs = {x: [] for x in layouts}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.runs):                # interleaved: machine noise hits all alike
            for x in layouts:
                line = f'run {i + 1}, {x}: floor'
                for t in transports:
                    floors[x, t].append(floor_once(a.cycles, tempfile.mkdtemp(dir=tmp), module.PROBE,
                                                   x, a.recorder, t))
                    line += f' {floors[x, t][-1][1]:.0f} us per cycle ({t})'
                if not a.no_graph:
                    options = dict(LAYOUTS[x])
                    if a.recorder:
                        options['record'] = os.path.join(tmp, f'{x}{i}.mcap')
                    graphs[x].append(module.run_once(GraphOptions(**options), tempfile.mkdtemp(dir=tmp)))
                    line += f', graph {graphs[x][-1][1]:.0f} us'
                print(line, file=sys.stderr, flush=True)
    for x in layouts:
        for t in transports:
            _report(x, a.recorder, floors[x, t], graphs[x], a.runs,
                    '' if transports == ['shm+udp'] else t)
        if len(transports) > 1:
            walls = {t: statistics.median(w for _, w in floors[x, t]) for t in transports}
            print(f'  {x}: floor per transport, us per cycle: '
                  + ', '.join(f'{t} {w:.0f} (x{w / walls[transports[0]]:.2f})' for t, w in walls.items()))


if __name__ == '__main__':
    sys.exit(main())

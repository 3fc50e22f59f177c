"""Robust under load and neighbours (the reliability issue), on the live graph.

Several tests load both cores with busy processes they start (bounded in time, ended by PID):
lockstep outcomes must not depend on the wall clock.
"""
import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import ros_test_env
from umis_control.launcher import Graph, GraphOptions, Monitor
from umis_control.model import forward_kinematics, load_description, load_model

pytestmark = pytest.mark.graph       # starts ROS processes

START = load_description().move('reference').start
BUSY = 'import time\nend = time.monotonic() + {seconds}\nwhile time.monotonic() < end:\n    pass\n'


@pytest.fixture
def busy_cores():
    """Both cores loaded (two spinning processes, at most 6 minutes), ended by PID."""
    procs = [subprocess.Popen([sys.executable, '-c', BUSY.format(seconds=360)]) for _ in range(2)]
    try:
        yield procs
    finally:
        for p in procs:
            p.kill()
            p.wait(timeout=10)


def _user_env():
    """A user's shell: the ROS defaults (no domain, no discovery range set)."""
    env = dict(os.environ)
    for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOCALHOST_ONLY', 'UMIS_DOMAIN_ID',
              'UMIS_NETWORK', 'ROS_STATIC_PEERS'):
        env.pop(k, None)
    return env


def _umis(*args, timeout=400):
    return subprocess.Popen([sys.executable, '-m', 'umis_control.cli', *args], env=_user_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _finish(proc, timeout=400):
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def _plant_states(path):
    """/umis/plant/joint_states decoded by Foxglove's mcap_ros2 (not our reader)."""
    from mcap_ros2.reader import read_ros2_messages
    rows = []
    for m in read_ros2_messages(path, topics=['/umis/plant/joint_states']):
        s = m.ros_msg
        rows.append((s.header.stamp.sec * 10**9 + s.header.stamp.nanosec,
                     tuple(s.position), tuple(s.velocity), tuple(s.effort)))
    return rows


def test_two_runs_under_load_record_bit_identical_plant_states(tmp_path, busy_cores):
    runs = []
    for i in range(2):
        path = str(tmp_path / f'run{i}.mcap')
        code, out, err = _finish(_umis('up', '--move', 'reference', '--perturbation', '10',
                                       '--perturbation-seed', '3', '--record', path, '--json'))
        assert code == 0, err[-3000:]
        result = json.loads(out)
        assert result['recorder']['missing'] == 0, result['recorder']     # nothing lost under load
        runs.append((result, _plant_states(path)))
    (r0, a), (r1, b) = runs
    assert r0['start_time'] == r1['start_time'] == pytest.approx(0.5025)   # the gated start
    # the run: from the start to the end of the move and its settling (0.5 s); after it, the
    # shutdown (Ctrl-C's timing is the wall clock's) is not part of the run's data. A tail
    # anomaly seen once in CI (two different states stamped 5.0100 s during the stop) is noted
    # for the reliability issue, not compared here.
    end_ns = int(round((r0['start_time'] + 4.0 + 0.5) * 1e9))
    a = [row for row in a if row[0] <= end_ns]
    b = [row for row in b if row[0] <= end_ns]
    assert len(a) == len(b) == end_ns // 2_500_000 + 1                     # every cycle, once
    assert a == b                                                          # bit for bit
    assert r0['tables'] == r1['tables']


def test_two_umis_up_at_once_on_the_default_domain_both_get_their_lone_figures(tmp_path):
    lone = _finish(_umis('up', '--no-record', '--json'))
    assert lone[0] == 0, lone[2][-3000:]
    procs = [_umis('up', '--no-record', '--json') for _ in range(2)]
    both = [_finish(p) for p in procs]
    results = []
    for code, out, err in both:
        assert code == 0, err[-3000:]
        results.append(json.loads(out))
        assert 'localhost-only discovery' in err and 'ROS domain' in err
    assert results[0]['ros_domain'] != results[1]['ros_domain']
    assert all(r['discovery_range'] == 'LOCALHOST' for r in results)
    for r in results:                                      # no cross-talk: the lone run's figures
        assert r['tables'] == json.loads(lone[1])['tables']


def test_separate_boards_start_and_run_the_move():
    code, out, err = _finish(_umis('up', '--separate-boards', '--no-record', '--json'))
    assert code == 0, err[-3000:]
    assert json.loads(out)['state'] == 'succeeded'


def test_an_unknown_payload_is_an_aborted_move_not_a_success():
    code, out, err = _finish(_umis('up', '--unknown-payload', '14', '--no-record', '--json'))
    result = json.loads(out)
    assert code == 1 and result['state'] == 'aborted' and 'tolerance' in result['reason'], result['reason']


def test_a_20_s_cartesian_line_under_load_succeeds(busy_cores, monkeypatch):
    """Planning takes seconds of wall time (more under load): sim time waits, nothing trips."""
    env = ros_test_env()
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    model = load_model()
    graph = Graph(GraphOptions(initial_positions=START, friction=False, friction_compensation='none'), env)
    graph.start()
    mon = None
    try:
        mon = Monitor('test_monitor_line')
        mon.wait_for_graph(graph, timeout=120)
        T0 = forward_kinematics(model, np.array(START))[-1]
        T1 = T0.copy()
        T1[:3, 3] += [-0.2, 0.0, 0.0]
        started = time.monotonic()
        rec = mon.run_goal(lambda: mon.send_cartesian([T1], [20.0]), 'line', graph, timeout=400)
        wall = time.monotonic() - started
    finally:
        if mon is not None:
            mon.close()
        graph.stop()
    assert rec.state == 'succeeded', rec.reason
    assert rec.duration == pytest.approx(20.0)
    assert not [e for e in rec.controller_events if e[1].startswith(('stopped', 'aborted'))]
    print(f'20 s line under load: {wall:.1f} s of wall time')


def test_realtime_up_reports_its_lateness_and_ends_honestly():
    """Real time: the watchdogs keep their 10 ms meaning, so whether a run succeeds depends on
    the machine's speed (bench/bench_realtime.py counts successes against the lockstep speed);
    what must hold always: every run says how late it was, and it either succeeds with the
    whole move or ends with the reason, never a move cut short counted as a success."""
    for _ in range(2):
        code, out, err = _finish(_umis('up', '--realtime', '--no-record', '--json'))
        result = json.loads(out)
        figures = result['realtime']
        assert figures['late_cycles'] is not None and figures['worst_lateness_ms'] >= 0, figures
        assert figures['stale_command_cycles'] is not None and figures['cycles'] > 400, figures
        if result['state'] == 'succeeded':
            assert code == 0 and result['tables']['max_joint_error'][5] < 0.2
            assert result['real_time_factor'] == pytest.approx(1.0, abs=0.05)
        else:
            assert code == 1 and result['state'] in ('aborted', 'rejected')
            # an honest end names its cause: a watchdog, a fault, lateness, or a reference
            # sample refused (its reason says which check)
            assert 'watchdog' in result['reason'] or 'fault' in result['reason'] \
                or 'late' in result['reason'] or 'reference refused' in result['reason'], \
                result['reason']

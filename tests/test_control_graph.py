"""The whole graph (plant, six boards, controller, trajectory) driven through its topics."""
import numpy as np
import pytest

from conftest import END_JOINTS_10_1, ros_test_env
from umis_control.launcher import Graph, GraphOptions, Monitor
from umis_control.model import forward_kinematics, load_description
from umis_control.trajectory import plan_named_move
from umis_sim.closed_loop import run_closed_loop
from umis_sim.plant import PlantOptions

pytestmark = pytest.mark.graph       # starts ROS processes

START = load_description().move('reference').start


@pytest.fixture
def graph_env(monkeypatch):
    env = ros_test_env()
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    return env


def _start(env, **kw):
    graph = Graph(GraphOptions(initial_positions=START, **kw), env)
    graph.start()
    try:
        monitor = Monitor('test_monitor')
        monitor.wait_for_graph(graph, timeout=90)
    except Exception:
        graph.stop()
        raise
    return graph, monitor


def _true_deviation(model, rec):
    ref = {int(round(t * 1e9)): T for t, T in zip(rec.ref_times, rec.tool_desired)}
    dev = [forward_kinematics(model, q)[-1][:3, 3] - ref[int(round(t * 1e9))][:3, 3]
           for t, q in zip(rec.times, rec.q_true) if int(round(t * 1e9)) in ref]
    return np.array(dev)


def test_reference_move_on_the_graph_matches_the_in_process_loop(graph_env, model):
    graph, mon = _start(graph_env, friction=False, friction_compensation='none', ideal_sensing=True)
    try:
        rec = mon.run_goal(lambda: mon.send_named('reference'), 'reference', graph)
    finally:
        mon.close()
        graph.stop()
    assert rec.state == 'succeeded', rec.reason
    assert [e[1] for e in rec.controller_events][:2] == ['started', 'finished']
    dev = _true_deviation(model, rec)
    assert len(dev) == 1601
    assert np.linalg.norm(dev, axis=1).max() < 1e-5               # the 1e-5 m
    assert np.max(np.abs(rec.q_true[-1] - END_JOINTS_10_1)) < 2e-4
    # the same cores stepped in one process, no DDS: the same numbers
    d = load_description()
    traj = plan_named_move(model, d.move('reference'), START, 0.0025)
    offline = run_closed_loop(d, traj, plant_options=PlantOptions(friction=False, initial_positions=START),
                              friction_compensation='none', ideal_sensing=True)
    off = (offline.tool_true - offline.tool_desired)[offline.tracking]
    assert np.allclose(np.linalg.norm(dev, axis=1).max(), np.linalg.norm(off, axis=1).max(), rtol=1e-6)


def test_joint_move_and_rejected_goals_leave_the_arm_holding(graph_env, model):
    # without plant friction: the wrist's Coulomb friction leaves steady errors of several
    # 1e-2 rad (as on the robot, table 10.1); this test is about the goals and the topics
    graph, mon = _start(graph_env, friction=False, friction_compensation='none')
    try:
        target = np.array(END_JOINTS_10_1)
        rec = mon.run_goal(lambda: mon.send_joint(model.joint_names, [target], [3.0]), 'joint', graph)
        assert rec.state == 'succeeded', rec.reason
        assert np.max(np.abs(rec.q_measured[-1] - target)) < 5e-3
        held = rec.q_measured[-1]

        far = forward_kinematics(model, held)[-1].copy()
        far[:3, 3] = [2.5, 0.0, 0.5]
        rec = mon.run_goal(lambda: mon.send_pose(far), 'unreachable', graph)
        assert rec.state == 'rejected' and 'unreachable' in rec.reason
        assert np.max(np.abs(rec.q_measured - held)) < 5e-3          # nothing moved

        outside = held.copy()
        outside[0] = 4.9                                               # joint_1 max is 4.50 rad
        rec = mon.run_goal(lambda: mon.send_joint(model.joint_names, [outside], [4.0]), 'limits', graph)
        assert rec.state == 'rejected' and 'joint limits' in rec.reason and 'joint_1' in rec.reason
        assert np.max(np.abs(rec.q_measured - held)) < 5e-3

        rec = mon.run_goal(lambda: mon.send_named('no_such_move'), 'unknown', graph)
        assert rec.state == 'rejected' and 'no move named' in rec.reason
    finally:
        mon.close()
        graph.stop()


def test_board_fault_mid_move_stops_the_move_and_holds(graph_env, model):
    from std_srvs.srv import Trigger
    from umis_msgs_py import topics
    graph, mon = _start(graph_env)
    client = mon.node.create_client(Trigger, topics.board_fault_service(3))
    fired = {}

    def during(monitor, statuses):
        starts = [float(v['start_time']) for _, s, _, v in statuses if s == 'accepted']
        if starts and not fired and monitor.last_measured_time > starts[0] + 1.0:
            fired['at'] = monitor.last_measured_time
            fired['future'] = client.call_async(Trigger.Request())
    try:
        assert client.wait_for_service(timeout_sec=10)
        rec = mon.run_goal(lambda: mon.send_named('reference'), 'reference', graph, settle=1.0,
                           during=during)
    finally:
        mon.close()
        graph.stop()
    assert fired, 'the fault was never injected'
    assert rec.state == 'aborted' and 'joint_board_3' in rec.reason, (rec.state, rec.reason)
    stops = [e for e in rec.controller_events if e[1].startswith('stopped')]
    assert stops and 'joint_board_3 in fault' in stops[0][1]
    t_stop = stops[0][0]
    after = rec.times > t_stop + 0.1
    # holding: no joint drifts after the stop; the move is not finished (axis 2 travels 0.46 rad)
    assert np.max(np.ptp(rec.q_measured[after], axis=0)) < 5e-3
    assert abs(rec.q_measured[-1][1] - END_JOINTS_10_1[1]) > 0.05

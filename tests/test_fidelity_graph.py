"""The `as_the_robot` profile on the live graph (issue 15): the plant, the boards and the
controller each take their part of it by name, and the reference move gives the figures of
the in-process loop (umis_sim.fidelity.run_move)."""
import pytest

from conftest import ros_test_env
from umis_control.graph_spec import GraphOptions
from umis_control.model import load_description
from umis_control.run import run_move as run_on_graph
from umis_sim.fidelity import profile, run_move

pytestmark = pytest.mark.graph       # starts ROS processes


@pytest.mark.parametrize('law', ['computed_torque', 'independent_pid'])
def test_the_profile_on_the_graph_gives_the_in_process_figures(law, tmp_path):
    d = load_description()
    _, offline, _ = run_move(d, profile(d, 'as_the_robot'), law)
    r = run_on_graph(GraphOptions(law=law, fidelity='as_the_robot', log_dir=str(tmp_path)),
                     'reference', env=ros_test_env())
    assert r['state'] == 'succeeded', (r['reason'], r['logs'])
    got = r['tables']
    # not bit for bit: the graph's move starts one cycle later (0.5025 s of sim time, the
    # in-process one at 0.5 s) and, with the arm's friction, what the hold before it leaves
    # is not the same to the bit; measured 0.05-0.5% apart (the ideal graph: 1e-6)
    assert got['max_joint_error'] == pytest.approx(offline['max_joint_error'], rel=0.02)
    for k in ('x', 'y', 'z'):
        assert got['max_tool_error'][k] == pytest.approx(offline['max_tool_error'][k], rel=0.02), k
    # and not the ideal emulator's (an order of magnitude below on axes 1-3)
    _, ideal, _ = run_move(d, profile(d, 'as_the_robot').without('friction').without('pid_cascade'), law)
    assert got['max_joint_error'][1] > 3 * ideal['max_joint_error'][1]

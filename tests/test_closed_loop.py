"""The in-process closed loop (same cores as the graph, no DDS): accuracy claims of the issue."""
import numpy as np
import pytest

from umis_control.model import load_description
from umis_control.trajectory import plan_named_move
from umis_sim.closed_loop import run_closed_loop
from umis_sim.plant import PlantOptions


@pytest.fixture(scope='module')
def setup(model):
    d = load_description()
    move = d.move('reference')
    return d, move, plan_named_move(model, move, move.start, 0.0025)


def _deviation(run):
    dev = (run.tool_true - run.tool_desired)[run.tracking]
    return np.abs(dev).max(axis=0), float(np.linalg.norm(dev, axis=1).max())


def test_exact_model_ideal_sensing_tracks_within_1e_5_m(setup):
    d, move, traj = setup
    run = run_closed_loop(d, traj, plant_options=PlantOptions(friction=False, initial_positions=move.start),
                          friction_compensation='none', ideal_sensing=True)
    _, norm = _deviation(run)
    assert norm < 1e-5
    assert run.tracking.sum() == len(traj)


def test_encoders_and_velocity_filter_cost_accuracy_but_stay_bounded(setup):
    d, move, traj = setup
    opts = PlantOptions(friction=False, initial_positions=move.start)
    ideal = _deviation(run_closed_loop(d, traj, plant_options=opts, friction_compensation='none',
                                       ideal_sensing=True))[1]
    quantised = _deviation(run_closed_loop(d, traj, plant_options=opts, friction_compensation='none'))[1]
    # one count is 4.8e-5 rad; about 1 m of lever arm: tens of micrometres
    assert 2 * ideal < quantised < 5e-4


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_with_10_percent_perturbation_hand_tuned_beats_response_time(setup, seed):   # table 9.1
    d, move, traj = setup
    opts = PlantOptions(friction=False, initial_positions=move.start, perturbation_percent=10,
                        perturbation_seed=seed)
    x = {}
    for gains in ('hand_tuned', 'response_time'):
        run = run_closed_loop(d, traj, plant_options=opts, gains=gains,
                              friction_compensation='none', ideal_sensing=True)
        x[gains] = _deviation(run)[0][0]
    assert x['hand_tuned'] < x['response_time']


def test_an_unknown_payload_aborts_on_the_tolerances_a_known_one_succeeds():
    """Issue: a 14 kg payload the controller is not told about 'succeeded' 12 cm off."""
    from umis_control.model import load_description
    from umis_control.trajectory import plan_named_move
    from umis_control.model.robot import RobotModel
    d = load_description()
    start = d.move('reference').start
    traj = plan_named_move(RobotModel.from_description(d), d.move('reference'), start, 0.0025)
    opts = PlantOptions(initial_positions=start, payload_mass=14.0)
    unknown = run_closed_loop(d, traj, plant_options=opts, settle_after=0.6)
    assert any(e.startswith('aborted: tolerance') for _, e in unknown.events), unknown.events
    known = run_closed_loop(d, traj, plant_options=opts, settle_after=0.6, controller_payload=14.0)
    assert [e for _, e in known.events if not e.startswith('drifting')] == ['started', 'finished'], known.events

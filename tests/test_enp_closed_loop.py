"""The ENP arm (seed 000) in the in-process closed loop: its named moves, planned as the
trajectory node plans them, tracked by the boards, supervisor and computed-torque law with the
model of its loop, on its plant with the loop closed by a pin (umis_sim.closed_loop)."""
import numpy as np
import pytest

from umis_control.model import forward_kinematics, load_description
from umis_control.model.coupled_chain import block_measures, serial_coordinates, violated_stops
from umis_control.model.robot import RobotModel
from umis_control.control.supervisor import Tolerances
from umis_control.trajectory import plan_named_move
from umis_sim.closed_loop import run_closed_loop
from umis_sim.plant import PlantOptions

ENP = 'config/enp.yaml'


@pytest.fixture(scope='module')
def enp_arm():
    d = load_description(ENP)
    model = RobotModel.from_description(d)
    plans = {name: plan_named_move(model, d.move(name), d.move(name).start, 1.0 / d.control.rate)
             for name in ('joint_sweep', 'line')}
    return d, model, plans


def tool_deviation(run) -> float:
    return float(np.linalg.norm((run.tool_true - run.tool_desired)[run.tracking], axis=1).max())


@pytest.mark.parametrize('name', ['joint_sweep', 'line'])
def test_the_moves_stay_inside_the_stops_and_away_from_the_singularities(enp_arm, name):
    """What the config's comment promises: inside the stops, alpha within 45 deg of 0 (its stop
    60), |det B| >= 0.029 m^3 (the sweep; 0.045 on the line), |det E| = |S5| >= 0.86, the wrist
    centre P (origin of frame 4) 0.24 m or more from axis 1."""
    d, model, plans = enp_arm
    trajectory = plans[name]
    for q in trajectory.positions[::10]:
        assert not violated_stops(model, q)
        m = block_measures(model, q, 4)
        assert abs(m.arm) > 0.025 and abs(m.wrist) > 0.85
        assert np.hypot(*forward_kinematics(model, q)[4, :2, 3]) > 0.2
    alpha = serial_coordinates(model, trajectory.positions.T)[2]
    assert np.max(np.abs(alpha)) < np.radians(45.0)
    if name == 'line':             # the tool on the line: 15 cm, orientation kept
        p = np.array([T[:3, 3] for T in trajectory.tool_poses])
        assert np.linalg.norm(p[-1] - p[0]) == pytest.approx(np.hypot(0.1, 0.1), abs=1e-9)
        direction = (p[-1] - p[0]) / np.linalg.norm(p[-1] - p[0])
        off_line = (p - p[0]) - np.outer((p - p[0]) @ direction, direction)
        assert np.max(np.linalg.norm(off_line, axis=1)) < 1e-9


@pytest.mark.parametrize('name', ['joint_sweep', 'line'])
def test_exact_model_and_ideal_sensing_track_within_1e_5_m(enp_arm, name):
    """The issue's figure: exact model, ideal sensing, no friction. Measured: 7.0e-6 m on the
    sweep, 4.0e-6 m on the line; joint errors 3e-5 rad at most."""
    d, model, plans = enp_arm
    move = d.move(name)
    run = run_closed_loop(d, plans[name], plant_options=PlantOptions(
        friction=False, initial_positions=move.start), friction_compensation='none',
        ideal_sensing=True)
    assert [e for _, e in run.events] == ['started', 'finished']
    assert run.tracking.sum() == len(plans[name])
    assert tool_deviation(run) < 1e-5
    assert np.max(np.abs(run.q_true - run.q_desired)) < 1e-4


def test_with_boards_encoders_and_friction_the_line_succeeds_within_its_tolerances(enp_arm):
    """The emulated robot: friction in the plant, 2000-count encoders and the boards' velocity
    filter, Coulomb compensation. Measured: tool 1.4e-4 m off the line, joints 1.2e-3 rad at
    most (axis 6), 5e-5 rad at the end; the loop's passive alpha from -20 to -10 deg, its stop
    60 deg."""
    d, model, plans = enp_arm
    move = d.move('line')
    run = run_closed_loop(d, plans['line'], plant_options=PlantOptions(
        initial_positions=move.start))
    assert [e for _, e in run.events] == ['started', 'finished']
    tolerances = Tolerances.from_settings(d.control)
    error = np.abs(run.q_true - run.q_desired)
    assert np.all(error[run.tracking].max(axis=0) < tolerances.path / 10)
    assert np.all(error[-1] < tolerances.goal / 10)
    assert tool_deviation(run) < 1e-3
    alpha = serial_coordinates(model, run.q_true.T)[2]
    passive = d.kinematics.passive_limits[0]
    assert passive.min + 0.5 < alpha.min() and alpha.max() < passive.max - 0.5
    assert not any(violated_stops(model, q) for q in run.q_true)

"""The emulated robot's imperfections (umis_sim.fidelity, issue 15): each changes what it
should, and the `as_the_robot` profile's figures against the seed's robot (table 10.3)."""
import dataclasses
import math

import numpy as np
import pytest

from umis_control.analysis.tables import SEED
from umis_control.model import load_description
from umis_control.model.description_schema import parse_description
from umis_control.model.errors import DescriptionError
from umis_sim.board import BoardConfig, JointBoard
from umis_sim.fidelity import EFFECTS, Imperfections, apply, board_phases, profile, run_move
from umis_sim.plant import Plant, PlantOptions


@pytest.fixture(scope='module')
def d():
    return load_description()


def _board(joint, **settings):
    return JointBoard(BoardConfig.for_joint(joint, **settings))


# --- encoders ---------------------------------------------------------------------------

def test_encoder_resolution_quantises_the_reported_positions_to_the_stated_counts(d):
    counts = 4096
    b = _board(d.joints[2], counts_per_rev=counts)
    res = 2 * math.pi / counts
    rng = np.random.default_rng(3)
    for q in rng.uniform(-3, 3, 50):
        r = b.process_samples([q] * 5, [0.0] * 5)
        n = r.position / res
        assert abs(n - round(n)) < 1e-9                      # a whole number of counts
        assert abs(r.position - q) <= res / 2 + 1e-12        # the nearest one
    # 0 (or absent): the description's 17-bit encoder
    assert _board(d.joints[2], counts_per_rev=0).config.counts_per_rev == 131072


# --- the drive: torque constant, current loop ------------------------------------------

def _drive(board, command, cycles):
    board.command(command, 0.0)
    out = []
    for k in range(cycles):
        out.extend(board.efforts_for_next_cycle(k * 0.0025).efforts)
        board.command(command, (k + 1) * 0.0025)
    return out


def test_torque_constant_error_scales_the_torque_and_the_axis_limit_still_holds(d):
    j = d.joints[3]                                   # axis 4: limit 117 N*m
    assert _drive(_board(j, torque_factor=1.08), 50.0, 2) == [pytest.approx(54.0)] * 10
    assert _drive(_board(j, torque_factor=0.93), -50.0, 1) == [pytest.approx(-46.5)] * 5
    assert max(_drive(_board(j, torque_factor=1.2), 110.0, 1)) == j.limits.effort


def test_current_loop_is_a_first_order_lag_averaged_over_each_servo_period(d):
    f, T = 400.0, 0.0005
    tau = 1 / (2 * math.pi * f)
    got = _drive(_board(d.joints[0], current_loop_bandwidth=f), 100.0, 2)
    # the mean over period p of 100 (1 - exp(-t / tau)), t in [p T, (p + 1) T]
    want = [100 * (1 - tau / T * (math.exp(-p * T / tau) - math.exp(-(p + 1) * T / tau)))
            for p in range(10)]
    assert got == pytest.approx(want, rel=1e-12)
    assert got[0] < 0.6 * 100 and got[-1] > 99.9
    assert _drive(_board(d.joints[0]), 100.0, 1) == [100.0] * 5      # 0 Hz: at once


def test_bad_drive_settings_are_refused_naming_the_joint(d):
    with pytest.raises(ValueError, match='joint_2: torque_factor'):
        _board(d.joints[1], torque_factor=3.0)
    with pytest.raises(ValueError, match='joint_2: current_loop_bandwidth'):
        _board(d.joints[1], current_loop_bandwidth=-1.0)


# --- unsynchronised boards --------------------------------------------------------------

def test_board_phases_are_drawn_per_control_board_and_shift_the_sampling_instant(d):
    im = Imperfections(board_phase_seed=7)
    phases = board_phases(im, 6, 5)
    drawn = np.random.default_rng(7).integers(0, 5, 2)         # the draw, independently
    assert phases == [int(drawn[0])] * 3 + [int(drawn[1])] * 3
    assert board_phases(Imperfections(), 6, 5) == [0] * 6
    # a board m periods out of phase reports the sample m servo periods old
    samples = [0.1 * k for k in range(5)]
    for m in range(5):
        b = _board(d.joints[0], phase_offset=m, ideal_sensing=True)
        assert b.process_samples(samples, [0.0] * 5).position == samples[4 - m]


# --- the arm's friction against the controller's estimate -------------------------------

def _push(factor, torque, steps=200):
    d = load_description()
    q0 = (2.9677, 2.0966, -1.0120, -0.2599, 2.6127, 1.7645)
    p = Plant(d, PlantOptions(gravity=False, friction_factor=factor, initial_positions=q0))
    try:
        for _ in range(steps):
            s = p.step([torque, 0, 0, 0, 0, 0])
        return s.positions[0] - q0[0]
    finally:
        p.close()


def test_friction_factor_scales_the_arms_friction_against_the_description(d):
    c = d.joints[0].friction.coulomb_positive            # 44 N*m on axis 1
    # 0.5 c net on M11 ~ 3 kg*m^2 for 0.1 s: about 0.04 rad
    assert abs(_push(1.0, 1.5 * c)) > 1e-2                # breaks away at c
    assert abs(_push(2.0, 1.5 * c)) < 1e-5                # held (the solver's creep: ~1e-6 rad)
    assert abs(_push(2.0, 2.5 * c)) > 1e-2                # breaks away at 2 c


# --- the controller's model error -------------------------------------------------------

def test_model_error_perturbs_the_controllers_model_not_the_arm(d):
    a = apply(d, Imperfections(model_error_percent=10.0, model_error_seed=1))
    ratios = [c.mass / l.mass for c, l in zip(a.controller_description.links, d.links)]
    assert all(0.9 <= r <= 1.1 for r in ratios) and any(abs(r - 1) > 0.01 for r in ratios)
    assert a.plant == {'friction_factor': 1.0, 'payload_mass': 0.0}
    b = apply(d, Imperfections(model_error_percent=10.0, model_error_seed=1))
    assert [l.mass for l in b.controller_description.links] == [l.mass for l in a.controller_description.links]


# --- profiles ---------------------------------------------------------------------------

def test_a_profile_with_a_bad_option_or_value_is_refused_naming_it(d):
    bad = dataclasses.replace(d, fidelity=(('p', (('friction_factr', 2.0),)),))
    with pytest.raises(ValueError, match=r'fidelity\.p\.friction_factr: unknown option'):
        profile(bad, 'p')
    bad = dataclasses.replace(d, fidelity=(('p', (('friction_factor', -1.0),)),))
    with pytest.raises(ValueError, match=r'fidelity\.p\.friction_factor: must be'):
        profile(bad, 'p')
    with pytest.raises(ValueError, match="no profile named 'nope'"):
        profile(d, 'nope')


def test_the_description_refuses_a_fidelity_section_that_is_not_a_mapping_of_options():
    import yaml
    from umis_control.model import default_description_path
    data = yaml.safe_load(default_description_path().read_text())
    data['fidelity']['p'] = {'friction_factor': 'high'}
    with pytest.raises(DescriptionError, match=r'fidelity\.p\.friction_factor: must be a number'):
        parse_description(data)
    data['assumptions'] = {k: v for k, v in data['assumptions'].items()
                           if not k.startswith('fidelity.')}
    data['fidelity'] = ['p']
    with pytest.raises(DescriptionError, match='fidelity: must be a mapping'):
        parse_description(data)


def test_without_switches_one_effect_back_to_ideal(d):
    im = profile(d, 'as_the_robot')
    assert im.without('friction').friction_factor == 1.0
    assert im.without('sensing').ideal_sensing is True
    assert im.without('board_phases').board_phase_seed == -1
    assert im.without('board_phases').friction_factor == im.friction_factor
    assert set(EFFECTS) >= {'friction', 'model_error', 'board_phases', 'torque_constant',
                            'current_loop', 'sensing', 'unmodelled_payload'}


# --- the profile against the robot (table 10.3) -----------------------------------------

@pytest.fixture(scope='module')
def robot_runs(d):
    im = profile(d, 'as_the_robot')
    return {law: run_move(d, im, law) for law in ('computed_torque', 'independent_pid')}


# the figures within a factor 2 of the seed's that the profile reaches (see the README:
# the computed-torque wrist axis 6 it does not)
REACHED = {'computed_torque': (1, 2, 3, 4, 5), 'independent_pid': (1, 2, 3, 4, 5, 6)}
REACHED_TOOL = {'computed_torque': ('x', 'z'), 'independent_pid': ('x',)}


def test_the_profile_reaches_the_robots_table_10_3_on_these_axes(robot_runs):
    for law, axes in REACHED.items():
        run, tables, _ = robot_runs[law]
        assert not [e for _, e in run.events if str(e).startswith(('aborted', 'stopped'))]
        for axis in axes:
            ours, seed = tables['max_joint_error'][axis - 1], SEED['table_10_3'][law][axis - 1]
            assert 0.5 <= ours / seed <= 2.0, (law, axis, ours, seed)


def test_the_profile_reaches_the_robots_table_10_4_on_these_coordinates(robot_runs):
    for law, coordinates in REACHED_TOOL.items():
        tool = robot_runs[law][1]['max_tool_error']
        for k in coordinates:
            assert 0.5 <= tool[k] / SEED['table_10_4'][law][k] <= 2.0, (law, k, tool[k])


def test_the_profiles_figures_do_not_move(robot_runs):
    """Lockstep: the same inputs give the same run; these are its figures (rad)."""
    # the figures below are printed to 6 significant digits (rounding: 5e-6 relative); the
    # in-process lockstep gives the same bits every run, so anything beyond is a change
    for law, want in PROFILE_FIGURES.items():
        got = robot_runs[law][1]['max_joint_error']
        assert got == pytest.approx(want, rel=2e-5, abs=1e-9), law
        tool = robot_runs[law][1]['max_tool_error']
        assert tool == pytest.approx(PROFILE_TOOL_FIGURES[law], rel=2e-5, abs=1e-9), law


def test_friction_makes_the_computed_torque_error_of_axes_1_to_3(d, robot_runs):
    """The ablation's main line: without the arm's friction above the controller's
    estimate, axes 1-3 track 5-50x better than with it (and than the robot)."""
    im = profile(d, 'as_the_robot').without('friction')
    _, off, _ = run_move(d, im, 'computed_torque')
    on = robot_runs['computed_torque'][1]
    for i in range(3):
        assert off['max_joint_error'][i] < on['max_joint_error'][i] / 4


PROFILE_FIGURES = {     # of the profile as shipped (friction factors 2 on axes 1-3 and 1 on the
    # wrist, the PID as a cascade: position gain 5.9 1/s, velocity loop 0.1 s), rad
    'computed_torque': [0.0148029, 0.0106301, 0.0102343, 0.0404042, 0.015035, 0.047965],
    'independent_pid': [0.0083217, 0.0355942, 0.0255929, 0.0137065, 0.0116016, 0.0132201],
}
PROFILE_TOOL_FIGURES = {     # rad (Euler X-Y-Z), m
    'computed_torque': {'phi': 0.289219, 'theta': 0.00404717, 'psi': 0.303266, 'x': 0.00582181,
                        'y': 0.00196979, 'z': 0.00137584},
    'independent_pid': {'phi': 0.0784185, 'theta': 0.00376942, 'psi': 0.080276, 'x': 0.0156747,
                        'y': 0.00311039, 'z': 0.00119548},
}


# --- the graph's nodes take the same options through their parameter schemas ------------

def test_board_and_plant_parameters_carry_the_options_to_the_cores(d):
    from umis_msgs_py.parameters import ParameterError
    from umis_sim.board_cycle import BOARD_PARAMETERS, build_board_cycle
    from umis_sim.plant_loop import PLANT_PARAMETERS, plant_options
    bc = build_board_cycle(BOARD_PARAMETERS.validate(
        {'axis': 4, 'encoder_counts_per_rev': 8192, 'torque_factor': 1.05,
         'current_loop_bandwidth': 1000.0}), d)
    cfg = bc.board.config
    assert (cfg.counts_per_rev, cfg.torque_factor, cfg.current_loop_bandwidth) == (8192, 1.05, 1000.0)
    default = build_board_cycle(BOARD_PARAMETERS.validate({'axis': 4}), d).board.config
    assert (default.counts_per_rev, default.torque_factor, default.current_loop_bandwidth) == \
        (d.joints[3].drive.encoder_counts_per_rev, 1.0, 0.0)
    with pytest.raises(ParameterError, match='torque_factor'):
        BOARD_PARAMETERS.validate({'axis': 1, 'torque_factor': 2.0})
    assert plant_options(PLANT_PARAMETERS.validate({'friction_factor': 2.0})).friction_factor == 2.0
    with pytest.raises(ParameterError, match='friction_factor'):
        PLANT_PARAMETERS.validate({'friction_factor': -1.0})


# --- the PID baseline as a drive's cascade ----------------------------------------------

def _cascade_on_an_inertia(friction, speed=0.2, seconds=6.0, position_gain=5.9):
    """The law in closed loop on one unit inertia with a constant Coulomb friction (an
    independent simulation: explicit Euler at 2 kHz, the law at 400 Hz), tracking a ramp."""
    from umis_control.control.gains import response_time_pid_gains
    from umis_control.control.laws import IndependentPID
    from umis_control.model import RobotModel
    model = RobotModel.from_description(load_description())
    law = IndependentPID(model, response_time_pid_gains(0.1, 6), 0.0025, np.ones(6),
                         position_gain=position_gain, velocity_response_time=0.1)
    q = qd = 0.0
    errors = []
    for k in range(int(seconds / 0.0025)):
        t = k * 0.0025
        q_d = speed * t
        errors.append(q_d - q)                    # the error the law sees at t
        tau = law.torque(np.full(6, q), np.full(6, qd), np.full(6, q_d), np.full(6, speed),
                         np.zeros(6))[0]
        for _ in range(5):
            acc = tau - friction * np.sign(qd) if qd != 0 or abs(tau) > friction else 0.0
            qd += acc * 0.0005
            q += qd * 0.0005
    return errors


def test_the_cascade_pid_follows_a_ramp_at_speed_over_position_gain_whatever_the_friction():
    """A drive's axis loop without velocity feed-forward: the following error is v / K_pos,
    the velocity integrator takes the friction (the robot's PID row: e_max ~ 0.17 s x v_max
    on every axis)."""
    for friction in (0.0, 0.5, 2.0):
        e = _cascade_on_an_inertia(friction)
        assert e[-1] == pytest.approx(0.2 / 5.9, rel=1e-3), friction
    assert _cascade_on_an_inertia(0.5, position_gain=11.8)[-1] == pytest.approx(0.2 / 11.8, rel=1e-3)


def test_the_cascade_is_the_profiles_pid_and_off_by_default(d):
    from umis_control.control import build_law
    from umis_control.model import RobotModel
    q0 = np.array(d.move('reference').start)
    ideal = build_law(RobotModel.from_description(d), 'independent_pid', 'hand_tuned', 0.0025,
                      'coulomb', 'desired', q_start=q0)
    assert ideal.position_gain == 0.0                       # the PID of (7.18)
    c = apply(d, profile(d, 'as_the_robot')).controller_description
    law = build_law(RobotModel.from_description(c), 'independent_pid', 'hand_tuned', 0.0025,
                    'coulomb', 'desired', q_start=q0)
    assert law.position_gain == 5.9
    a = 4.73 / 0.1
    assert (law.velocity_kv, law.velocity_ki) == (pytest.approx(2 * a), pytest.approx(a * a))
    with pytest.raises(ValueError, match='pid_position_gain'):
        Imperfections(pid_position_gain=-1.0)


# --- per-axis friction factors ---------------------------------------------------------

def test_friction_factors_per_axis_scale_each_axis_and_a_bad_list_is_refused(d):
    q0 = (2.9677, 2.0966, -1.0120, -0.2599, 2.6127, 1.7645)
    p = Plant(d, PlantOptions(friction_factor=(2.0, 1.0, 1.0, 1.0, 1.0, 3.0), initial_positions=q0))
    try:
        base = np.array([[j.friction.coulomb_positive, j.friction.coulomb_negative,
                          j.friction.viscous_positive, j.friction.viscous_negative] for j in d.joints])
        assert np.array_equal(p._friction[0], 2.0 * base[0]) and np.array_equal(p._friction[5], 3.0 * base[5])
        assert np.array_equal(p._friction[1:5], base[1:5])
    finally:
        p.close()
    with pytest.raises(ValueError, match='friction_factor: must be a finite factor >= 0, or 6'):
        Plant(d, PlantOptions(friction_factor=(2.0, 1.0)))
    with pytest.raises(ValueError, match='friction_factor: one factor per axis'):
        apply(d, Imperfections(friction_factor=(2.0, 1.0)))
    with pytest.raises(ValueError, match='friction_factor: must be a number'):
        Imperfections(friction_factor=(2.0, -1.0, 1, 1, 1, 1))


# --- the nodes take the profile by name --------------------------------------------------

def test_each_nodes_fidelity_parameter_gives_it_its_part_of_the_profile(d):
    from umis_control.control.controller_setup import CONTROLLER_PARAMETERS, build_controller
    from umis_sim.board_cycle import BOARD_PARAMETERS, build_board_cycle
    from umis_sim.plant_loop import PLANT_PARAMETERS, plant_options
    im = profile(d, 'as_the_robot')
    a = apply(d, im)
    for axis in range(1, 7):
        cfg = build_board_cycle(BOARD_PARAMETERS.validate({'axis': axis, 'fidelity': 'as_the_robot'}),
                                d).board.config
        assert cfg.torque_factor == a.drawn['torque_factors'][axis - 1]
        assert cfg.phase_offset == a.phase_offsets[axis - 1]
        assert cfg.current_loop_bandwidth == im.current_loop_bandwidth
    po = plant_options(PLANT_PARAMETERS.validate({'fidelity': 'as_the_robot', 'payload_mass': 1.0}), d)
    assert po.friction_factor == (2.0, 2.0, 2.0, 1.0, 1.0, 1.0)
    assert po.payload_mass == 1.0 + im.unmodelled_payload_mass
    c = build_controller(CONTROLLER_PARAMETERS.validate({'fidelity': 'as_the_robot'}), d)
    assert [l.mass for l in c.model.description.links] == \
        [l.mass for l in a.controller_description.links] != [l.mass for l in d.links]
    ideal = build_controller(CONTROLLER_PARAMETERS.validate({}), d)
    assert [l.mass for l in ideal.model.description.links] == [l.mass for l in d.links]
    with pytest.raises(ValueError, match="no profile named 'nope'"):
        build_board_cycle(BOARD_PARAMETERS.validate({'axis': 1, 'fidelity': 'nope'}), d)
    with pytest.raises(ValueError, match="no profile named 'nope'"):
        plant_options(PLANT_PARAMETERS.validate({'fidelity': 'nope'}), d)


def test_the_graph_passes_the_profile_to_plant_boards_and_controller_and_nothing_by_default():
    from umis_control.graph_spec import GraphOptions, graph_nodes
    nodes = {n.name: n.params for n in graph_nodes(GraphOptions(fidelity='as_the_robot'))}
    for name in ('plant', 'joint_boards', 'controller'):
        assert nodes[name]['fidelity'] == 'as_the_robot', name
    assert 'fidelity' not in nodes['trajectory']
    ideal = graph_nodes(GraphOptions())
    assert not any('fidelity' in n.params for n in ideal)      # the ideal graph's command lines

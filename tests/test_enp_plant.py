"""The ENP arm's plant (seed 000): pybullet with its parallelogram closed by a pin, checked
against the model's loop dynamics (umis_control.model.coupled_dynamics).

The plant is the tree of the real mechanism (turret, upper arm, crank, coupler, forearm,
wrist), one revolute joint per motor plus the passive elbow alpha and the coupler's pivot,
the coupler's free end b pinned to the forearm (JOINT_POINT2POINT). pybullet cannot give
inverse dynamics of a closed chain, so forward dynamics are compared: the accelerations of
the constrained system under given motor torques against the model's ``forward_dynamics``.
"""
import hashlib
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from umis_control.model import (ModelError, forward_dynamics, gravity_torque, kinetic_energy,
                                load_description, mass_matrix, violated_stops)
from umis_control.model.urdf import urdf_string
from umis_control.model.urdf_loop import loop_tree
from umis_sim.plant import Plant, PlantOptions

from test_enp_dynamics import ALPHA_STOP, L2, L3, enp, random_inside  # noqa: F401 (the fixture)

STATES = 200


# --- the URDF ------------------------------------------------------------------------------

def test_umis_urdf_is_byte_for_byte_what_it_was():
    """The serial generator is untouched (sha256 of its output before the loop URDF came, the
    source path in its header comment replaced: it says where the clone is)."""
    import re
    d = load_description()

    def digest(payload):
        text = re.sub(r'<!-- Generated from .* by ', '<!-- Generated from DESCRIPTION by ',
                      urdf_string(d, payload))
        return hashlib.sha256(text.encode()).hexdigest()
    assert digest(0.0) == 'd1dcad1fcc8ab1646e5b8d2aae42853905bb3b6676b598442f53762621a84fb0'
    assert digest(2.0) == '46a18d2210b865eb5286a2e979ff707cd6d4b352467d84372691f3fb9b739f47'


def test_enp_urdf_is_the_mechanisms_tree(enp):
    tree = loop_tree(enp.description)
    assert urdf_string(enp.description) == tree.urdf
    root = ET.fromstring(tree.urdf)
    moving = [j.get('name') for j in root.iter('joint') if j.get('type') == 'continuous']
    # one joint per motor (motor 3 turns the crank) and two passive ones: the loop's
    # four pivots O (twice: upper arm and crank), c, a; the fourth, b, is the pin
    assert sorted(moving) == sorted(enp.joint_names + ['alpha', 'coupler_joint'])
    assert tree.motor_joint_names == enp.joint_names
    by_name = {j.name: j for j in tree.joints}
    assert by_name['joint_3'].coefficients.tolist() == [0, 0, 1, 0, 0, 0]      # the crank
    assert by_name['alpha'].coefficients.tolist() == [0, -1, 1, 0, 0, 0]       # elbow, passive
    assert by_name['coupler_joint'].coefficients.tolist() == [0, 1, -1, 0, 0, 0]
    assert by_name['alpha'].motor == by_name['coupler_joint'].motor == -1
    parents = {j.find('child').get('link'): j.find('parent').get('link')
               for j in root.iter('joint')}

    def carrier(link):                 # the moving link a frame is fixed to
        while parents[link].startswith('axis_') is False and parents[link] != 'base_link':
            link = parents[link]
        return parents[link]
    assert carrier('coupler') == 'axis_coupler_joint'
    assert parents['axis_coupler_joint'] == 'coupler_step_1'           # off the crank's frame
    assert carrier('coupler_step_1') == 'axis_joint_3'
    (closure,) = tree.closures
    # the secondary chain (2.8): b is L2 along the coupler from a, L3 along y_c from c
    assert (closure.parent_link, closure.child_link) == ('coupler', 'forearm')
    assert closure.point_in_parent == pytest.approx([L2, 0.0, 0.0], abs=1e-15)
    assert closure.point_in_child == pytest.approx([0.0, L3, 0.0], abs=1e-15)
    links = {l.get('name'): l for l in root.iter('link')}
    for body in enp.description.links + enp.description.loop_bodies:
        inertial = links[body.name].find('inertial')
        assert float(inertial.find('mass').get('value')) == body.mass
        assert float(inertial.find('inertia').get('ixx')) == body.inertia[0][0]


def test_the_loop_closes_on_the_closed_loops_angles(enp, rng):
    tree = loop_tree(enp.description)
    for _ in range(20):
        q = rng.uniform(-math.pi, math.pi, 6)
        assert tree.closure_gaps(tree.coupling @ q).max() < 1e-15
        opened = tree.coupling @ q
        opened[[j.name for j in tree.joints].index('alpha')] += 1e-3
        assert tree.closure_gaps(opened).max() == pytest.approx(L3 * 1e-3, rel=1e-6)


def test_a_coupling_without_loop_bodies_is_still_refused(enp):
    import dataclasses
    serial_equivalent = dataclasses.replace(enp.description, loop_bodies=())
    with pytest.raises(ModelError, match='without loop bodies'):
        urdf_string(serial_equivalent)


def test_pybullet_reads_every_bodys_mass_and_inertia(enp):
    import pybullet
    plant = Plant(enp.description)
    try:
        names = {pybullet.getJointInfo(plant.body, i, physicsClientId=plant.client)[12].decode(): i
                 for i in range(pybullet.getNumJoints(plant.body, physicsClientId=plant.client))}
        rotors = dict(plant.closed_chain.tree.rotors)       # N^2 J_m about the motor's axis
        assert sorted(rotors) == ['crank', 'turret', 'upper_arm', 'wrist_4', 'wrist_5', 'wrist_6']
        for body in enp.description.links + enp.description.loop_bodies:
            info = pybullet.getDynamicsInfo(plant.body, names[body.name],
                                            physicsClientId=plant.client)
            assert info[0] == pytest.approx(body.mass)
            expected = np.array(body.inertia) + rotors.get(body.name, np.zeros((3, 3)))
            assert np.sort(info[2]) == pytest.approx(np.sort(np.diag(expected)), rel=1e-6)
            assert info[3] == pytest.approx(body.center_of_mass, abs=1e-12)
    finally:
        plant.close()


# --- forward dynamics of the closed chain against the model ---------------------------------

def measured_accelerations(plant, q, qd, tau):
    """Accelerations (rad/s^2) of the constrained pybullet system under ``tau``, and the
    state they belong to: one step from the closed state (q, qd), then
    a = (v_2 - v_1) / dt over the next. The parallelogram's passive angles are linear in q
    (alpha = theta_3 - theta_2), so the pin's velocity-level constraint is exact along the
    motion and semi-implicit Euler's a = M^-1 (tau - V - G) at (q_1, v_1) holds to round-off;
    the first step only sets the solver going from a state it did not reach itself."""
    plant.reset(q, qd)
    s1 = plant.step(tau)
    s2 = plant.step(tau)
    return (s2.velocities - s1.velocities) / plant.options.time_step, s1


def relative_error(a, a_model) -> float:
    """|a - a_model| / |a_model| (2-norms)."""
    return float(np.linalg.norm(a - a_model) / np.linalg.norm(a_model))


def random_case(enp, rng):
    q = random_inside(enp, rng)
    qd = rng.uniform(-0.5, 0.5, 6) * enp.velocity_limits
    tau = gravity_torque(enp, q) + mass_matrix(enp, q) @ rng.uniform(-5.0, 5.0, 6)
    return q, qd, tau


def test_closed_chain_accelerations_are_the_models_on_200_states(enp, rng):
    """Gravity on, no friction, the plant's own step (2 kHz). Measured: max 4.1e-9 (median
    4.0e-10) relative, the issue asked 1e-6 (1000 solver sweeps at most: 5e-5 on one state,
    the rotors' inertia slows the solver). What is left is the pin's Baumgarte term (erp
    0.2 of a round-off gap of 1e-16 m, over dt^2: about 1e-9 rad/s^2) and the solver's
    tolerance; with erp 0 and 200 full sweeps it is 1e-11."""
    plant = Plant(enp.description, PlantOptions(friction=False))
    try:
        worst = 0.0
        for _ in range(STATES):
            q, qd, tau = random_case(enp, rng)
            a, s1 = measured_accelerations(plant, q, qd, tau)
            worst = max(worst, relative_error(a, forward_dynamics(enp, s1.positions,
                                                                  s1.velocities, tau)))
            assert plant.closure_error() < 1e-10
    finally:
        plant.close()
    assert worst < 1e-8


def test_with_friction_the_accelerations_are_the_models_with_its_friction(enp, rng):
    """Each motor's friction (5.19) is its velocity motor's force bound c + mu |qd|; while the
    joint slides the solver applies exactly that, at the plant's own 2 kHz: with its rotor
    (0.032 kg*m^2) no wrist axis stops within a period (without, the 4.5e-5 kg*m^2 of axis 6
    under 0.42 N*m did, and the step had to be 10 us)."""
    plant = Plant(enp.description, PlantOptions())
    try:
        worst = 0.0
        for _ in range(50):
            q, _, tau = random_case(enp, rng)
            qd = rng.choice([-1.0, 1.0], 6) * rng.uniform(0.2, 0.5, 6) * enp.velocity_limits
            a, s1 = measured_accelerations(plant, q, qd, tau)
            worst = max(worst, relative_error(a, forward_dynamics(
                enp, s1.positions, s1.velocities, tau, friction=True)))
    finally:
        plant.close()
    assert worst < 1e-8


def test_the_comparison_sees_a_one_percent_error_in_the_bodies(enp, rng):
    """The same measurement against a plant whose masses and inertias are off by up to 1 %."""
    plant = Plant(enp.description, PlantOptions(friction=False, perturbation_percent=1.0,
                                                perturbation_seed=1))
    try:
        q, qd, tau = random_case(enp, rng)
        a, s1 = measured_accelerations(plant, q, qd, tau)
    finally:
        plant.close()
    assert relative_error(a, forward_dynamics(enp, s1.positions, s1.velocities, tau)) > 1e-4


# --- energy, closure, holding ----------------------------------------------------------------

def free_run_energy_drift(enp, time_step: float):
    """The free closed chain (no gravity, friction, torque, stops) for 2 s from a moving
    start: the largest |E - E_0| / E_0 of E = 1/2 qd^T M qd, and the largest pin gap (m)."""
    start = enp.description.pose('verification_4')
    plant = Plant(enp.description, PlantOptions(
        time_step=time_step, gravity=False, friction=False, stop_torque=0.0,
        initial_positions=start, initial_velocities=(0.5, 0.4, 0.6, 2.0, -2.0, 3.0)))
    try:
        s = plant.read()
        energy0 = kinetic_energy(enp, s.positions, s.velocities)
        drift, gap, alpha = 0.0, 0.0, []
        every = int(round(0.01 / time_step))
        for k in range(int(round(2.0 / time_step))):
            s = plant.step(np.zeros(6))
            if k % every == 0:
                drift = max(drift, abs(kinetic_energy(enp, s.positions, s.velocities) - energy0))
                gap = max(gap, plant.closure_error())
                alpha.append(s.positions[2] - s.positions[1])
    finally:
        plant.close()
    assert max(np.abs(alpha)) < ALPHA_STOP          # the run stays on the parallelogram's side
    return drift / energy0, gap


def test_the_free_closed_chain_keeps_its_energy_and_stays_closed(enp):
    """Measured: 5.4e-4 of E_0 at 2 kHz, 2.7e-4 at 4 kHz (semi-implicit Euler's first-order
    energy error, bounded, no drift of the loop's making; 8e-5 before the rotors, whose
    0.8 kg*m^2 hold most of E_0); pin gap 8e-15 m."""
    drift, gap = free_run_energy_drift(enp, 0.0005)
    half_step_drift, _ = free_run_energy_drift(enp, 0.00025)
    assert drift < 8e-4
    assert 0.45 < half_step_drift / drift < 0.55      # first order in the step: the integrator's
    assert gap < 1e-12


def test_with_gravity_the_driven_loop_stays_closed(enp, rng):
    """Gravity, friction, torques that move the arm about (inside its stops). Measured: 6e-11 m,
    the solver's tolerance where the motors' friction goes from sticking to sliding (solved
    to convergence, 2000 sweeps, it is 3e-16 m). A stop's impact opens it by up to 3e-9 m
    for a step, closed again by the Baumgarte term within a few."""
    q0 = enp.description.pose('verification_4')
    plant = Plant(enp.description, PlantOptions(initial_positions=q0))
    hold = gravity_torque(enp, q0)
    try:
        worst = 0.0
        for k in range(2000):
            t = k * plant.options.time_step
            s = plant.step(hold + 3.0 * np.sin(3.0 * t + np.arange(6))
                           * np.array([1, 1, 1, 0.05, 0.05, 0.05]))
            if k % 50 == 0:
                worst = max(worst, plant.closure_error())
                assert not violated_stops(enp, s.positions)
        assert np.max(np.abs(s.positions - q0)) > 0.05          # it did move
    finally:
        plant.close()
    assert worst < 1e-9


def hold_drift(enp, q0, friction: bool, duration: float = 2.0, start=None) -> np.ndarray:
    """max |q - q_0| (rad) every 0.25 s while the constant G(q_0) alone holds the arm
    (started at ``start``, default q_0)."""
    plant = Plant(enp.description, PlantOptions(
        initial_positions=tuple(q0 if start is None else start), friction=friction))
    try:
        tau = gravity_torque(enp, q0)
        drift = []
        for k in range(1, int(round(duration / plant.options.time_step)) + 1):
            s = plant.step(tau)
            if k % 500 == 0:
                drift.append(float(np.max(np.abs(s.positions - q0))))
    finally:
        plant.close()
    return np.array(drift)


@pytest.mark.parametrize('pose, friction', [('ik_example', False), ('verification_4', True),
                                            ('random', True)])
def test_the_plant_holds_under_the_models_gravity_torque(enp, rng, pose, friction):
    """G(q_0), no brake, for 2 s; the issue asked 1e-3 rad. Measured: 2.4e-13 rad without
    friction at ik_example (the wrist hangs), 1e-8 rad with friction (the plant as it runs:
    stiction holds the rest, the solver's creep is 5e-9 rad/s: umis_sim/closed_chain.py)."""
    q0 = random_inside(enp, rng) if pose == 'random' else np.array(enp.description.pose(pose))
    assert hold_drift(enp, q0, friction).max() < 1e-6


def test_unheld_by_friction_the_arm_leaves_as_the_model_linearised_says(enp):
    """Without friction, verification_4 is an unstable equilibrium: started 1e-7 rad along the
    unstable eigenvector of -M^-1 dG/dq (the upper arm falling, axis 2 mostly), the arm leaves
    as exp(lambda t), lambda^2 its eigenvalue (3.21 /s with the rotors' 0.8 kg*m^2; 16.2 /s
    before them, the wrist leaving first). Measured 3.205 /s from 1 s to 2 s."""
    q0 = np.array(enp.description.pose('verification_4'))
    h = 1e-6
    dG = np.array([(gravity_torque(enp, q0 + e) - gravity_torque(enp, q0 - e)) / (2 * h)
                   for e in np.eye(6) * h]).T
    values, vectors = np.linalg.eig(np.linalg.solve(mass_matrix(enp, q0), -dG))
    k = int(np.argmax(values.real))
    rate = math.sqrt(values.real[k])
    direction = vectors[:, k].real / np.max(np.abs(vectors[:, k].real))
    drift = hold_drift(enp, q0, friction=False, start=q0 + 1e-7 * direction)
    measured = math.log(drift[7] / drift[3]) / 1.0               # 1.0 s to 2.0 s
    assert measured == pytest.approx(rate, rel=0.01)


def test_the_passive_elbow_stops_at_its_stop(enp):
    """Motor 3 drives the forearm down against alpha's stop (-60 deg): the elbow holds it."""
    q0 = np.array(enp.description.pose('verification_4'))
    plant = Plant(enp.description, PlantOptions(initial_positions=q0))
    push = gravity_torque(enp, q0) - np.array([0.0, 0.0, 6.0, 0.0, 0.0, 0.0])
    try:
        for _ in range(4000):
            s = plant.step(push)
        assert s.positions[2] - s.positions[1] == pytest.approx(-ALPHA_STOP, abs=1e-4)
        # what is left is the stop motor's return speed at its penetration (measured 4e-5 rad
        # at 50 /s: 2e-3 rad/s reported, the position stays)
        assert abs(s.velocities[2] - s.velocities[1]) < 3e-3
        assert plant.closure_error() < 1e-8
    finally:
        plant.close()


def test_step_cycle_is_step_row_by_row_on_the_loop(enp, rng):
    q0 = random_inside(enp, rng)
    efforts = gravity_torque(enp, q0) + rng.uniform(-1.0, 1.0, (5, 6))
    brakes = np.zeros((5, 6), dtype=bool)
    brakes[3:, 0] = True
    by_period, at_once = (Plant(enp.description, PlantOptions(initial_positions=q0))
                          for _ in range(2))
    try:
        rows = [by_period.step(e, b) for e, b in zip(efforts, brakes)]
        pos, vel, _ = at_once.step_cycle(efforts, brakes)
        assert np.array_equal(pos, [r.positions for r in rows])
        assert np.array_equal(vel, [r.velocities for r in rows])
    finally:
        by_period.close()
        at_once.close()


def test_motor_3_reads_the_crank_which_is_the_forearms_absolute_angle(enp):
    """theta_3 (the model's, the crank's joint, motor 3's encoder) = theta_2 + alpha, the
    forearm's absolute angle, with alpha read on pybullet's passive elbow."""
    import pybullet
    q0 = np.array(enp.description.pose('verification_4'))
    plant = Plant(enp.description, PlantOptions(initial_positions=q0, friction=False))
    tree = plant.closed_chain.tree
    elbow = plant.closed_chain.tree_joints[[j.name for j in tree.joints].index('alpha')]
    try:
        hold = gravity_torque(enp, q0)
        for k in range(400):
            s = plant.step(hold + np.array([0.0, 0.5, -0.5, 0.0, 0.0, 0.0]))
        alpha = pybullet.getJointState(plant.body, elbow, physicsClientId=plant.client)[0]
    finally:
        plant.close()
    assert abs(s.positions[2] - q0[2]) > 0.01                       # the crank turned
    assert s.positions[2] == pytest.approx(s.positions[1] + alpha, abs=1e-12)


def test_the_self_locking_axes_brakes_hold_the_arm(enp):
    """Brakes on axes 1-3 (self-locking, drive.brake) and no torque at all: the arm stays
    (the wrist, brakeless, is held by its friction). Without the brakes it falls 0.23 rad in
    1 s (1 rad before the rotors' inertia)."""
    q0 = np.array(enp.description.pose('verification_4'))
    assert [j.drive.brake for j in enp.description.joints] == [True] * 3 + [False] * 3
    plant = Plant(enp.description, PlantOptions(initial_positions=q0))
    try:
        for _ in range(2000):
            s = plant.step(np.zeros(6), np.ones(6, dtype=bool))
    finally:
        plant.close()
    assert np.max(np.abs(s.positions - q0)) < 1e-6


def test_the_in_process_loop_runs_the_enp_arm_on_its_closed_loop_plant(enp):
    """Boards, supervisor and computed-torque law (umis_sim.closed_loop) on this plant: the
    arm's axes 1-3 follow a 1.5 s joint move (measured: 6.7e-4 rad while moving, 1.9e-4 at the
    end; 4.6e-3 and 5e-4 before the rotors' inertia), the wrist holds (1e-5). Moved, the wrist
    tracks too (tests/test_enp_closed_loop.py); without its rotors (0.032 kg*m^2) it lagged by
    0.35 rad, the law's PD torques on 1e-4 kg*m^2 smaller than the viscous friction."""
    from umis_control.trajectory.plan import plan_joint_move
    from umis_sim.closed_loop import run_closed_loop
    d = enp.description
    q0 = np.array(d.pose('verification_4'))
    q1 = q0 + np.radians([20.0, -15.0, 10.0, 0.0, 0.0, 0.0])
    trajectory = plan_joint_move(enp, q0, [q1], [1.5], 1.0 / d.control.rate)
    run = run_closed_loop(d, trajectory, plant_options=PlantOptions(initial_positions=tuple(q0)))
    assert [event for _, event in run.events] == ['started', 'finished']
    assert np.max(np.abs(run.q_true[-1, :3] - q1[:3])) < 2e-3
    assert np.max(np.abs(run.q_true - run.q_desired)) < 1e-2


def test_a_payload_at_the_tool_point_is_what_the_model_with_that_payload_holds(enp):
    """0.5 kg at the tool point (the loop URDF's ``tool`` link): the model with the payload
    (with_payload) holds it, the model without lets it move."""
    from umis_control.model import RobotModel
    from umis_control.model.payload import with_payload
    q0 = np.array(enp.description.pose('verification_4'))
    loaded = RobotModel.from_description(with_payload(enp.description, 0.5))
    drift = {}
    for name, model in (('with', loaded), ('without', enp)):
        plant = Plant(enp.description, PlantOptions(initial_positions=q0, friction=False,
                                                    payload_mass=0.5))
        try:
            tau = gravity_torque(model, q0)
            for _ in range(400):
                s = plant.step(tau)
        finally:
            plant.close()
        drift[name] = float(np.max(np.abs(s.positions - q0)))
    assert drift['with'] < 1e-9 and drift['without'] > 1e-3


def test_reset_puts_either_arm_at_a_state(enp, model, rng):
    for arm in (model, enp):
        q = random_inside(enp, rng) if arm is enp else model.lower_limits + 0.5
        qd = rng.uniform(-0.5, 0.5, 6)
        plant = Plant(arm.description)
        try:
            s = plant.reset(q, qd)
            assert np.array_equal(s.positions, q) and np.allclose(s.velocities, qd, atol=1e-15)
            if arm is enp:
                assert plant.closure_error() < 1e-15
            with pytest.raises(ValueError, match='positions'):
                plant.reset(q[:5], qd)
        finally:
            plant.close()


def test_a_passive_stop_on_a_motors_joint_is_refused(enp):
    import dataclasses
    from umis_control.model.description_records import PassiveLimit
    k = dataclasses.replace(enp.description.kinematics,
                            passive_limits=(PassiveLimit('theta_2', 1, 0.0, 1.0),))
    with pytest.raises(ValueError, match='every passive stop must be on a passive joint'):
        Plant(dataclasses.replace(enp.description, kinematics=k))

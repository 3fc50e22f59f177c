"""The plant's compiled motor targets equal the numpy version they replaced, bit for bit."""
import numpy as np
import pytest

from umis_sim._plant_kernels import motor_targets, motor_targets_reference


def test_motor_targets_equal_the_numpy_reference_bit_for_bit(rng):
    n = 6
    lower, upper = -np.full(n, 2.0), np.full(n, 2.0)
    friction = rng.uniform(0.0, 20.0, (n, 4))
    has_brake = np.array([True, True, True, False, False, False])
    target, force = np.zeros(n), np.zeros(n)
    cases = 0
    for _ in range(2000):
        q = rng.uniform(-2.5, 2.5, n)              # some past the stops
        qd = rng.normal(0.0, 1.0, n) * rng.integers(0, 2, n)   # some exactly at rest
        brakes = rng.integers(0, 2, n).astype(bool)
        motor_targets(q, qd, brakes, has_brake, lower, upper, friction, 50.0, 5e3, 4e3,
                      target, force)
        t_ref, f_ref = motor_targets_reference(q, qd, brakes, has_brake, lower, upper, friction,
                                               50.0, 5e3, 4e3)
        assert np.array_equal(target, t_ref) and np.array_equal(force, f_ref)
        cases += int(np.any(np.abs(q) > 2.0) and np.any(brakes & has_brake))
    assert cases > 100          # the stops and the brakes were exercised, not only friction


def test_a_cycle_at_once_equals_its_periods_one_by_one(rng):
    from umis_control.model import load_description
    from umis_sim.plant import Plant, PlantOptions
    d = load_description()
    start = d.move('reference').start
    efforts = rng.normal(0.0, 30.0, (5, d.dof))
    brakes = np.zeros((5, d.dof), dtype=bool)
    brakes[3:, 1] = True
    by_period, at_once = Plant(d, PlantOptions(initial_positions=start)), Plant(d, PlantOptions(initial_positions=start))
    try:
        rows = [by_period.step(e, b) for e, b in zip(efforts, brakes)]
        pos, vel, eff = at_once.step_cycle(efforts, brakes)
        assert np.array_equal(pos, [r.positions for r in rows])
        assert np.array_equal(vel, [r.velocities for r in rows])
        assert np.array_equal(eff, efforts) and at_once.time == by_period.time
        assert np.array_equal(at_once.read().positions, by_period.read().positions)
        with pytest.raises(ValueError, match='finite'):
            efforts[2, 0] = np.nan
            at_once.step_cycle(efforts, brakes)
    finally:
        by_period.close()
        at_once.close()

"""The registry of control laws and the typed choices of build_law (enums from strings)."""
import numpy as np
import pytest

from conftest import JOINTS_3_91
from umis_control.control import (FRICTION_COMPENSATIONS, GAINS, LAW_REGISTRY, LAWS,
                                  ComputedTorque, ControlLaw, FrictionCompensation,
                                  FrictionVelocity, GainsMethod, LawOptions, build_law,
                                  parse_choice, register_law)

PERIOD = 0.0025
HAND_TUNED_KP = (1100.0, 1050.0, 1050.0, 1100.0, 1050.0, 1050.0)     # (9.6), 1/s^2
HAND_TUNED_KV = (25.0,) * 6                                          # (9.7), 1/s


def test_the_choices_are_tuples_of_strings_in_the_order_of_today():
    assert LAWS == ('computed_torque', 'computed_torque_pid', 'independent_pid')
    assert GAINS == ('hand_tuned', 'natural_frequency', 'response_time')
    assert FRICTION_COMPENSATIONS == ('none', 'coulomb', 'full')
    for choices in (LAWS, GAINS, FRICTION_COMPENSATIONS):
        assert isinstance(choices, tuple) and all(type(c) is str for c in choices)


@pytest.mark.parametrize('enum', [GainsMethod, FrictionCompensation, FrictionVelocity])
def test_enums_round_trip_from_strings(enum):
    for member in enum:
        assert enum(member.value) is member
        assert parse_choice(enum, member.value, 'x') is member
        assert parse_choice(enum, member, 'x') is member
        assert str(member) == member.value and f'{member}' == member.value


def test_a_bad_choice_names_the_value_and_the_choices():
    with pytest.raises(ValueError, match="gains: expected one of hand_tuned, natural_frequency, "
                                         "response_time, got 'fast'"):
        parse_choice(GainsMethod, 'fast', 'gains')


@pytest.mark.parametrize('law', LAWS)
@pytest.mark.parametrize('gains', GAINS)
def test_every_registered_law_builds(model, law, gains):
    built = build_law(model, law, gains, PERIOD, q_start=JOINTS_3_91)
    assert isinstance(built, ControlLaw) and built.name == law
    tau = built.torque(JOINTS_3_91, np.zeros(6), JOINTS_3_91, np.zeros(6), np.zeros(6))
    assert tau.shape == (6,) and np.isfinite(tau).all()


def test_gains_methods_keep_their_strings(model):
    for gains in GAINS:
        assert build_law(model, 'computed_torque', gains, PERIOD).gains.method == gains
        pid = build_law(model, 'computed_torque_pid', gains, PERIOD)
        assert pid.gains.method == f'{gains}+integral' and type(pid.gains.method) is str
    assert build_law(model, 'independent_pid', 'hand_tuned', PERIOD,
                     q_start=JOINTS_3_91).gains.method == 'response_time_pid'


def test_the_config_holds_the_seed_hand_tuned_gains(model):            # (9.6), (9.7)
    law = build_law(model, 'computed_torque', GainsMethod.HAND_TUNED, PERIOD)
    assert tuple(law.gains.kp) == HAND_TUNED_KP and tuple(law.gains.kv) == HAND_TUNED_KV


def test_enums_and_strings_build_the_same_law(model, rng):
    a = build_law(model, 'computed_torque', 'response_time', PERIOD, 'full', 'measured')
    b = build_law(model, 'computed_torque', GainsMethod.RESPONSE_TIME, PERIOD,
                  FrictionCompensation.FULL, FrictionVelocity.MEASURED)
    assert a.friction is FrictionCompensation.FULL and a.friction == 'full'
    for _ in range(20):
        args = [JOINTS_3_91 + rng.uniform(-0.1, 0.1, 6)] + [rng.uniform(-1, 1, 6) for _ in range(4)]
        assert np.array_equal(a.torque(*args), b.torque(*args))


@pytest.mark.parametrize('argument, call, fragment', [
    ('law', dict(law='pd'), "law: expected one of computed_torque, computed_torque_pid, "
                            "independent_pid, got 'pd'"),
    ('gains', dict(gains='fast'), "gains: expected one of hand_tuned, natural_frequency, "
                                  "response_time, got 'fast'"),
    ('friction', dict(friction='viscous'), "friction compensation: expected one of none, "
                                           "coulomb, full, got 'viscous'"),
    ('friction_velocity', dict(friction_velocity='true'),
     "friction velocity: expected one of desired, measured, got 'true'"),
])
def test_unknown_names_raise_naming_the_choices(model, argument, call, fragment):
    kwargs = dict(law='computed_torque', gains='hand_tuned', period=PERIOD) | call
    with pytest.raises(ValueError) as info:
        build_law(model, **kwargs)
    assert str(info.value) == fragment


def test_the_independent_pid_needs_its_start(model):
    with pytest.raises(ValueError, match='independent_pid: needs the start configuration'):
        build_law(model, 'independent_pid', 'hand_tuned', PERIOD)


@pytest.fixture
def registry_entry():
    """Unregisters what a test registers."""
    names = []
    yield names
    for name in names:
        LAW_REGISTRY.unregister(name)
    assert LAW_REGISTRY.names() == LAWS


def test_a_new_law_is_one_class_and_one_entry(model, registry_entry):
    class Gravity(ControlLaw):
        """Gravity compensation only: tau = G(q)."""
        name = 'gravity_only'

        @classmethod
        def build(cls, model, options: LawOptions):
            c = model.description.control
            from umis_control.control import gains_from_settings
            return cls(model, gains_from_settings(options.gains, c, model.dof), options.period)

        def torque(self, q, qd, q_d, qd_d, qdd_d):
            from umis_control.model import gravity_torque
            return self._saturate(gravity_torque(self.model, q))

    register_law(Gravity)                               # the one entry
    registry_entry.append('gravity_only')
    law = build_law(model, 'gravity_only', 'hand_tuned', PERIOD)
    assert isinstance(law, Gravity) and 'gravity_only' in LAW_REGISTRY.names()
    from umis_control.model import gravity_torque
    assert np.array_equal(law.torque(JOINTS_3_91, 0, 0, 0, 0),
                          np.clip(gravity_torque(model, JOINTS_3_91), -law.limits, law.limits))


def test_the_registry_refuses_a_name_twice_and_a_class_without_one(registry_entry):
    with pytest.raises(ValueError, match="'computed_torque' is registered already"):
        register_law(type('Again', (ComputedTorque,), {}))
    with pytest.raises(TypeError, match='needs a class attribute `name`'):
        register_law(type('Nameless', (), {}))

"""Parameter schemas: validated once, the bad value named; the descriptor carries the ranges."""
import os

import pytest

from umis_msgs_py.parameters import MODES, Parameter, ParameterError, ParameterSchema

SCHEMA = ParameterSchema(
    Parameter('mode', 'lockstep', 'lockstep or real time', choices=MODES),
    Parameter('rate', 0.5, 'a probability', low=0.0, high=1.0),
    Parameter('latency', 1, 'cycles', low=0, high=1),
    Parameter('timeout', 0.01, 's', low=0.0),
    Parameter('axes', [0], 'axes', check=lambda v: None if all(a >= 0 for a in v) else f'negative axis in {v}'))


def test_defaults_validate():
    p = SCHEMA.validate({})
    assert (p.mode, p.rate, p.latency, p.timeout, p.axes) == ('lockstep', 0.5, 1, 0.01, [0])


@pytest.mark.parametrize('name, value, words', [
    ('mode', 'fast', 'parameter mode: expected one of lockstep, realtime'),
    ('rate', 1.5, 'parameter rate: must be <= 1.0'),
    ('latency', -1, 'parameter latency: must be >= 0'),
    ('timeout', float('nan'), 'parameter timeout: got NaN'),
    ('axes', [1, -2], 'parameter axes: negative axis'),
])
def test_bad_value_names_the_parameter(name, value, words):
    with pytest.raises(ParameterError, match=words.replace('[', r'\[')):
        SCHEMA.validate({name: value})


def test_unknown_and_duplicate_names():
    with pytest.raises(ParameterError, match='unknown parameter'):
        SCHEMA.validate({'rat': 0.1})
    with pytest.raises(ValueError, match='declared twice'):
        ParameterSchema(Parameter('a', 1, ''), Parameter('a', 2, ''))


def test_constraints_in_words():
    assert SCHEMA['mode'].constraints() == 'one of lockstep, realtime'
    assert SCHEMA['rate'].constraints() == '0.0..1.0'
    assert SCHEMA['timeout'].constraints() == '>= 0.0'


@pytest.mark.graph
def test_declared_on_a_node_with_ranges_and_refused_at_start():
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.parameter import Parameter as RosParameter
    from umis_msgs_py.params import StartupError, declare_schema
    from umis_msgs_py.isolation import lease_domain
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    lease = lease_domain()          # a domain of its own: no other test's participants on it
    context = Context()
    rclpy.init(context=context, domain_id=lease.domain)
    try:
        node = Node('schema_test', context=context, start_parameter_services=False)
        p = declare_schema(node, SCHEMA, latency=0)
        assert p.latency == 0 and p.mode == 'lockstep'
        d = node.describe_parameter('rate')
        assert d.read_only and d.floating_point_range[0].to_value == 1.0
        assert node.describe_parameter('mode').additional_constraints == 'one of lockstep, realtime'
        node.destroy_node()
        for override, words in ((RosParameter('rate', value=2.0), 'parameter rate: expected 0.0..1.0, got 2.0'),
                                (RosParameter('mode', value='x'), 'parameter mode: expected one of'),
                                (RosParameter('rate', value='x'), 'parameter rate: expected a float')):
            node = Node('schema_test', context=context, start_parameter_services=False,
                        parameter_overrides=[override])
            with pytest.raises(StartupError, match=words):
                declare_schema(node, SCHEMA)
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
        lease.release()


def test_log_levels_and_throttling_can_alternate_through_one_helper():
    """rclpy refuses a call site whose severity or filter changes: the shells' log helper
    gives each (level, throttled) its own (a controller died on this mid-move)."""
    from rclpy.logging import get_logger
    from umis_msgs_py.runner import log
    logger = get_logger('umis_log_test')
    for level, throttled in (('error', False), ('warn', False), ('info', False),
                             ('warn', True), ('error', True), ('error', False)):
        log(logger, level, f'{level} {throttled}', throttled=throttled)


STRING_VALUES_CHILD = """
import json, os, sys
import rclpy
from rclpy.node import Node
from umis_control.launcher import _ros_args
values = json.loads(sys.argv[1])
rclpy.init(args=['test', *_ros_args(values)], domain_id=int(os.environ['ROS_DOMAIN_ID']))
node = Node('args_test', start_parameter_services=False)
defaults = {str: 'default', list: ['default'], bool: False, int: 0}
for k, v in values.items():
    node.declare_parameter(k, defaults[type(v)])     # the value must come from the args
    got = node.get_parameter(k).value
    assert got == v, (k, got, v)
node.destroy_node()
rclpy.shutdown()
print('ok')
"""


@pytest.mark.graph
def test_string_values_reach_the_node_as_given_whatever_they_hold():
    """`umis record -o '*'` used to die in rcl (an unquoted `*` is a YAML alias). The node runs
    in a child process on a domain of its own: a participant destroyed in the test session's
    process once never returned (Fast DDS's set_listener, waiting on a discovery callback of a
    participant of another test's graph on the shared test domain), and CI hung."""
    import json
    import subprocess
    import sys
    from umis_msgs_py.isolation import isolated_environment
    values = {'star': '*', 'empty': '', 'colon': 'a: b', 'bracket': '[x', 'quote': "it's \"q\"",
              'list': ['*', 'a: b', ''], 'number_text': '1e3', 'flag': True, 'count': 3}
    env, lease = isolated_environment(dict(os.environ))
    try:
        r = subprocess.run([sys.executable, '-c', STRING_VALUES_CHILD, json.dumps(values)], env=env,
                           capture_output=True, text=True, timeout=120)
    finally:
        lease.release()
    assert r.returncode == 0 and r.stdout.strip().endswith('ok'), r.stdout + r.stderr

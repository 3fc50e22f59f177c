"""The launch file, loaded with stand-ins for `launch` / `launch_ros` (not on PyPI): it makes
exactly the nodes of the graph specification that `umis up` starts, with the same
parameters, from installed console scripts."""
import importlib.util
import pathlib
import sys
import types

import pytest

from umis_control.graph_spec import GraphOptions, graph_nodes
from umis_control.model import load_description

ROOT = pathlib.Path(__file__).resolve().parents[1]


class _Action:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context[self.name]


@pytest.fixture
def launch_file(monkeypatch):
    mods = {name: types.ModuleType(name) for name in
            ('launch', 'launch.actions', 'launch.substitutions', 'launch_ros', 'launch_ros.actions')}
    mods['launch'].LaunchDescription = lambda actions: list(actions)
    for n in ('DeclareLaunchArgument', 'ExecuteProcess', 'OpaqueFunction', 'SetEnvironmentVariable',
              'TimerAction'):
        setattr(mods['launch.actions'], n, type(n, (_Action,), {}))
    mods['launch.substitutions'].LaunchConfiguration = _LaunchConfiguration
    mods['launch_ros.actions'].Node = type('Node', (_Action,), {})
    for name, mod in mods.items():
        monkeypatch.setitem(sys.modules, name, mod)
    spec = importlib.util.spec_from_file_location('umis_launch', ROOT / 'launch' / 'umis.launch.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run(module, **args):
    description = module.generate_launch_description()
    declared = {a.args[0]: a.kwargs['default_value'] for a in description
                if type(a).__name__ == 'DeclareLaunchArgument'}
    graph = [a for a in description if type(a).__name__ == 'OpaqueFunction'][0]
    return graph.kwargs['function'](dict(declared, **args))


@pytest.mark.parametrize('args', [{}, {'move': 'reference', 'record': 'run.mcap'},
                                  {'mode': 'realtime', 'law': 'independent_pid'}])
def test_the_launch_file_makes_the_specified_nodes(launch_file, args):
    actions = _run(launch_file, **args)
    nodes = [a for a in actions if type(a).__name__ == 'Node']
    values = dict({k: v for k, v in launch_file.ARGUMENTS.items()}, **args)
    expected = graph_nodes(launch_file.options_from(values))
    assert [n.kwargs['executable'] for n in nodes] == [s.executable for s in expected]
    assert [n.kwargs['parameters'] for n in nodes] == [[s.params] for s in expected]
    setup = (ROOT / 'setup.py').read_text()
    for s in expected:
        assert f"'{s.executable} = " in setup
    env = {a.args[0]: a.args[1] for a in actions if type(a).__name__ == 'SetEnvironmentVariable'}
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    goal = [a for a in actions if type(a).__name__ == 'TimerAction']
    if args.get('move'):
        cmd = goal[0].kwargs['actions'][0].kwargs['cmd']
        assert '--wait-matching-subscriptions' in cmd and "{data: 'reference'}" in cmd
        plant = [s for s in expected if s.name == 'plant'][0].params
        assert plant['initial_positions'] == list(load_description().move('reference').start)
        assert [s for s in expected if s.name == 'trajectory'][0].params['first_goal_at'] == 0.5
    else:
        assert not goal


def test_the_launch_file_and_umis_up_start_the_same_graph(launch_file):
    """`umis up` (GraphOptions with the move's start) and the launch file: the same specs."""
    values = dict(launch_file.ARGUMENTS, move='reference')
    up = GraphOptions(initial_positions=tuple(load_description().move('reference').start))
    assert graph_nodes(launch_file.options_from(values)) == graph_nodes(up)


def test_an_unknown_move_fails_before_any_node(launch_file):
    with pytest.raises(KeyError, match='no move named'):
        _run(launch_file, move='nope')


def test_the_callers_plant_parameters_win_and_boards_with_the_plant_are_one_process():
    from umis_control.graph_spec import GraphOptions, graph_nodes
    nodes = {s.name: s for s in graph_nodes(GraphOptions(record='/tmp/x.mcap',
                                                         extra_plant_params={'recorder_lag_cycles': 7}))}
    assert nodes['plant'].params['recorder_lag_cycles'] == 7
    wired = {s.name: s for s in graph_nodes(GraphOptions(boards_with_plant=True, ideal_sensing=True))}
    assert 'joint_boards' not in wired and wired['plant'].executable == 'plant_with_boards'
    assert wired['plant'].module_args == ('--with-boards',)
    assert wired['plant'].params['ideal_sensing'] is True and wired['plant'].params['wait_for_controller'] is True
    with pytest.raises(ValueError, match='on the bus'):
        graph_nodes(GraphOptions(boards_with_plant=True, separate_boards=True))

"""`umis demo --robot NAME`: a shipped description by name; bad names refused before anything
starts (the runs themselves: tests/test_enp_graph.py runs `umis up` on the same moves)."""
import pytest

from umis_control.cli import main
from umis_control.model import load_description
from umis_control.model.description import default_description_path, shipped_description_path


def test_robot_names_are_the_shipped_descriptions():
    assert shipped_description_path('umis') == default_description_path()
    enp = load_description(shipped_description_path('enp'))
    assert enp.name == 'enp' and [m.name for m in enp.moves] == ['joint_sweep', 'line']
    assert not any(m.name == 'reference' for m in enp.moves)   # so the demo of its moves


@pytest.mark.parametrize('argv, message', [
    (['demo', '--robot', 'nope'], '--robot nope: no shipped description nope.yaml (shipped: enp, umis)'),
    (['demo', '--robot', 'enp', '--config', 'config/enp.yaml'], '--robot and --config: give one'),
])
def test_a_bad_robot_is_refused_naming_it(capsys, argv, message):
    assert main(argv) == 2
    assert message in capsys.readouterr().err

"""The fault catalogue on the live graph: each fault meets the outcome the README promises.

Each case starts its own graph (a free ROS domain, localhost discovery), runs the reference
move, injects its fault 1 s into it and checks: the cause named (not the boards that
noticed), the arm's motion after detection, the final state, sim time going on or stopping
with a clear end (umis_control.faults holds the promises; `umis faults` prints the table).
"""
import json

import pytest

from umis_control.faults import CATALOGUE, run_fault

pytestmark = pytest.mark.graph       # starts ROS processes


@pytest.mark.parametrize('case', CATALOGUE, ids=[c.name for c in CATALOGUE])
def test_fault_meets_its_promise(case, tmp_path):
    outcome = run_fault(case, str(tmp_path))
    summary = {k: outcome[k] for k in ('detection_ms', 'move_state', 'message', 'plant_says',
                                       'sim_time_after', 'max_motion_after_detection_rad')}
    assert outcome['ok'], f'{case.name}: {outcome["problems"]}\n{json.dumps(summary, indent=1)}'
    if case.cause:                           # the first report names the cause
        assert outcome['detection_ms'] is not None and outcome['detection_ms'] < 100.0, summary

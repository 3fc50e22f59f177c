"""A hostile or buggy client on a graph holding the arm (the hostile-input issue's live fuzz):
330 malformed messages (seeded) over every topic the nodes subscribe to that carries data
they must judge message by message (reference stream, the five goal topics, board reports,
encoder frames, statuses, /diagnostics, a board's own status, the recorder's progress). The
command topics (effort command, drives) are refused wholesale once a second publisher is on
them: tests/test_trust_graph.py. Run by bench/bench_hostile.py (its --json figures)."""
import json
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.graph       # starts ROS processes

BENCH = os.path.join(os.path.dirname(__file__), '..', 'bench', 'bench_hostile.py')


def test_330_malformed_messages_crash_nothing_move_nothing_and_are_refused_with_a_reason():
    r = subprocess.run([sys.executable, BENCH, '--messages', '330', '--seed', '11', '--json'],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out['unmatched'] == [], out['unmatched']             # every topic reached a subscriber
    assert len(out['sent']) == 13 and sum(out['sent'].values()) == 330
    assert all(n >= 25 for n in out['sent'].values()), out['sent']
    assert out['died'] == [] and out['tracebacks'] == [], (out['died'], out['tracebacks'], out['log_tails'])
    assert out['worst_motion_rad'] < 5e-3, out['worst_motion_rad']
    assert out['time_went_on'], ('sim time stopped after the fuzz', out['log_tails'])
    logged = out['logged']
    # refusals are logged with their reason by the nodes that received them: the trajectory
    # node (goals, the stream's own statuses), the controller (reports, reference, statuses),
    # the boards (encoder frames from a second publisher)
    for node in ('trajectory.log', 'controller.log', 'joint_boards.log'):
        assert logged[node]['warn'] + logged[node]['error'] > 0, (node, logged)

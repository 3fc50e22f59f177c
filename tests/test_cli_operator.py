"""The operator's commands' bad input (exit 2, naming what is wrong, before any ROS node
exists) and the request `umis move` builds from its arguments."""
import json

import pytest

from umis_control.cli import main


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize('argv, words', [
    (['move'], 'give exactly one of NAME, --joints, --pose, --via (got none)'),
    (['move', 'reference', '--joints', '1', '2', '3', '4', '5', '6'], 'got NAME, --joints'),
    (['move', 'reference', '--duration', '2'], '--duration: only with --joints or --pose'),
    (['move', 'reference', '--goal-id', 'a b'], "--goal-id 'a b': expected 1-64 characters"),
    (['move', '--via', '/nonexistent/via.yaml'], '/nonexistent/via.yaml'),
    (['reset', '9'], 'AXIS 9: expected 1..6'),
    (['fault', '0'], 'AXIS 0: expected 1..6'),
    (['move', 'reference', '--domain', '300'], '--domain 300: must be in 0..232'),
])
def test_bad_input_exits_2_naming_it(capsys, argv, words):
    code, out, err = _run(capsys, *argv)
    assert code == 2 and words in err, err


def test_a_bad_via_file_names_the_file_and_the_point(tmp_path, capsys):
    path = tmp_path / 'via.yaml'
    path.write_text('- {joints: [0, 0, 0, 0, 0, 0], time: 2.0}\n- {joints: [0, 0, 0], time: 3.0}\n')
    code, _, err = _run(capsys, 'move', '--via', str(path))
    assert code == 2 and f'{path}: via[1].joints: expected 6 numbers, got 3' in err, err


def test_the_request_of_a_via_file_is_its_list(tmp_path):
    import argparse
    from umis_control.cli_operator import build_request
    path = tmp_path / 'via.yaml'
    path.write_text('- {joints: [2.9677, 2.0966, -1.0120, 0.2, 2.3, 2.2], time: 2.0}\n'
                    '- {joints: [2.9677, 2.0966, -1.0120, -0.2599, 2.6127, 1.7645], time: 4.0}\n')
    args = argparse.Namespace(goal_id='v1', name=None, joints=None, pose=None, via=str(path),
                              duration=None, config=None)
    request = build_request(args)
    assert request == {'goal_id': 'v1', 'via': [
        {'joints': [2.9677, 2.0966, -1.0120, 0.2, 2.3, 2.2], 'time': 2.0},
        {'joints': [2.9677, 2.0966, -1.0120, -0.2599, 2.6127, 1.7645], 'time': 4.0}]}
    from umis_control.trajectory.goal_request import parse_request
    parsed = parse_request(json.dumps(request), 6)            # what the trajectory node reads
    assert parsed.via_kind == 'joints' and parsed.via_times == (2.0, 4.0)


def test_a_fresh_goal_id_is_valid_and_new_each_time():
    from umis_control.operator_client import fresh_goal_id
    from umis_control.trajectory.goal_request import GOAL_ID_PATTERN
    ids = {fresh_goal_id() for _ in range(100)}
    assert len(ids) == 100 and all(GOAL_ID_PATTERN.fullmatch(i) for i in ids)


class _Client:
    """Stands in for the operator client: each service's answer as given."""
    domain = 0

    def __init__(self, answers):
        self.answers = answers

    def trigger(self, services, timeout):
        return {s: self.answers[s] for s in services}

    def close(self):
        pass


@pytest.mark.parametrize('answer, code, words', [
    (None, 4, 'no service /umis/joint_board_5/inject_fault within 10 s'),
    ((None, 'no reply within 10 s (the request may have been carried out)'), 4,
     '/umis/joint_board_5/inject_fault: no reply within 10 s'),
    ((True, 'joint_5: injected fault'), 0, 'ok: joint_5: injected fault'),
    ((False, 'joint_5: not reset: x'), 1, 'refused: joint_5: not reset: x'),
])
def test_a_service_found_but_silent_is_not_reported_missing(monkeypatch, capsys, answer, code, words):
    """CI once: `umis fault 5` said the service was not found when it may only have lost the
    reply (std_srvs replies are dropped when the server has not matched the client yet)."""
    import umis_control.cli_operator as cli_operator
    monkeypatch.setattr(cli_operator, '_client', lambda args, follow_signals=False: _Client(
        {'/umis/joint_board_5/inject_fault': answer}))
    got, out, err = _run(capsys, 'fault', '5', '--wait', '10')
    assert got == code and words in out, (out, err)
    if answer is not None and answer[0] is None:
        assert 'no service' not in out

"""Sweeps (umis sweep): the spec checked naming the key, runs expanded and named stably, the
same runs on a Dask cluster equal to the serial loop bit for bit, a scheduler and workers
started as separate processes, a worker killed mid-sweep losing no run, a rerun skipping
finished runs."""
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

from umis_control.cli import main as umis_main
from umis_control.sweep import SpecError, expand_runs, parse_spec, run_id

SMALL = {'name': 'small', 'fixed': {'friction': False, 'friction_compensation': 'none',
                                    'ideal_sensing': True},
         'grid': {'gains': ['hand_tuned', 'response_time'], 'perturbation_percent': [10, 30],
                  'perturbation_seed': [1, 2]}}
VOLATILE = ('wall_s', 'host')


def _same(rows_a, rows_b):
    key = lambda r: r['run_id']                                        # noqa: E731
    a = [{k: v for k, v in r.items() if k not in VOLATILE} for r in sorted(rows_a, key=key)]
    b = [{k: v for k, v in r.items() if k not in VOLATILE} for r in sorted(rows_b, key=key)]
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x.keys() == y.keys()
        for k in x:
            assert x[k] == y[k] or (isinstance(x[k], float) and math.isnan(x[k]) and math.isnan(y[k])), (k, x[k], y[k])


# --- the spec, in process ------------------------------------------------------------------
@pytest.mark.parametrize('data, words', [
    ({'grid': {'gainz': ['hand_tuned']}}, "grid: unknown key 'gainz'"),
    ({'grid': {'gains': []}}, 'grid.gains: expected a non-empty list'),
    ({'grid': {'gains': ['fast']}}, 'grid.gains\\[0\\]: expected one of hand_tuned'),
    ({'grid': {'perturbation_percent': [10, -5]}}, 'grid.perturbation_percent\\[1\\]: must be >= 0.0'),
    ({'grid': {'perturbation_seed': [1.5]}}, 'perturbation_seed\\[0\\]: expected an integer'),
    ({'fixed': {'friction': 'yes'}, 'grid': {'gains': ['hand_tuned']}}, 'fixed.friction: expected true or false'),
    ({'fixed': {'law': 'computed_torque'}}, 'empty sweep'),
    ({'grid': {'gains': ['hand_tuned']}, 'seeds': 3}, "unknown key 'seeds'"),
    ({'sample': {'n': 0, 'ranges': {'payload_mass': [0, 1]}}}, 'sample.n: expected an integer >= 1'),
    ({'sample': {'n': 2, 'ranges': {'gains': [0, 1]}}}, "sample.ranges: 'gains' is not a numeric"),
])
def test_a_bad_spec_is_refused_naming_the_key(data, words):
    with pytest.raises(SpecError, match=words):
        parse_spec(data, 'spec')


def test_the_command_exits_2_naming_the_key(tmp_path, capsys):
    spec = tmp_path / 'bad.yaml'
    spec.write_text('grid:\n  perturbation_percent: [0, 500]\n')
    assert umis_main(['sweep', str(spec), '-o', str(tmp_path / 'out.csv')]) == 2
    assert 'grid.perturbation_percent[1]: must be <= 100.0, got 500' in capsys.readouterr().err
    spec.write_text('grid:\n  move: [reference, nowhere]\n')
    assert umis_main(['sweep', str(spec), '-o', str(tmp_path / 'out.csv')]) == 2
    assert "move 'nowhere'" in capsys.readouterr().err
    assert not (tmp_path / 'out.csv').exists()                 # nothing ran, nothing written


def test_runs_expand_as_the_grid_with_stable_names():
    runs = expand_runs(parse_spec(SMALL))
    assert len(runs) == 8 and len({r['run_id'] for r in runs}) == 8
    assert {(r['gains'], r['perturbation_percent'], r['perturbation_seed']) for r in runs} == {
        (g, float(p), s) for g in ('hand_tuned', 'response_time') for p in (10, 30) for s in (1, 2)}
    assert all(r['ideal_sensing'] and not r['friction'] for r in runs)
    assert runs[0]['run_id'] == run_id(runs[0]) == expand_runs(parse_spec(SMALL))[0]['run_id']
    sampled = expand_runs(parse_spec({'sample': {'n': 5, 'seed': 3, 'ranges': {
        'perturbation_percent': [0, 50], 'perturbation_seed': [1, 9]}}}))
    assert len(sampled) == 5 and all(0 <= r['perturbation_percent'] <= 50 for r in sampled)
    assert sampled == expand_runs(parse_spec({'sample': {'n': 5, 'seed': 3, 'ranges': {
        'perturbation_percent': [0, 50], 'perturbation_seed': [1, 9]}}}))


# --- running it: processes ------------------------------------------------------------------
@pytest.fixture(scope='module')
def serial(tmp_path_factory):
    from umis_control.sweep.execute import run_sweep
    out = str(tmp_path_factory.mktemp('serial') / 'serial.csv')
    return run_sweep(parse_spec(SMALL), out, serial=True, progress=None)


@pytest.mark.graph
def test_a_local_cluster_of_two_workers_equals_the_serial_loop(serial, tmp_path):
    from umis_control.sweep.execute import run_sweep
    assert serial['ran'] == 8 and serial['errors'] == 0
    assert all(r['state'] == 'succeeded' for r in serial['rows'])
    out = run_sweep(parse_spec(SMALL), str(tmp_path / 'cluster.csv'), workers=2, progress=None)
    assert out['ran'] == 8 and out['errors'] == 0
    _same(out['rows'], serial['rows'])
    assert len({r['host'] for r in out['rows']}) == 2          # both workers took runs
    again = run_sweep(parse_spec(SMALL), str(tmp_path / 'cluster.csv'), workers=2, progress=None)
    assert (again['ran'], again['skipped']) == (0, 8)          # resumable: nothing redone
    _same(again['rows'], serial['rows'])


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


@pytest.mark.graph
def test_a_scheduler_and_workers_as_processes_and_a_worker_killed_mid_sweep(serial, tmp_path):
    from umis_control.sweep.execute import ResultTable, run_sweep
    dask = os.path.join(os.path.dirname(sys.executable), 'dask')
    port = _free_port()
    address = f'tcp://127.0.0.1:{port}'
    procs = []

    def start(args):
        procs.append(subprocess.Popen([dask, *args], stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, start_new_session=True))
        return procs[-1]
    try:
        start(['scheduler', '--host', '127.0.0.1', '--port', str(port), '--no-dashboard'])
        workers = [start(['worker', address, '--nworkers', '1', '--nthreads', '1',
                          '--no-dashboard', '--name', f'w{i}']) for i in range(2)]
        out_path = str(tmp_path / 'killed.csv')
        result = {}
        sweep = threading.Thread(target=lambda: result.update(
            run_sweep(parse_spec(SMALL), out_path, scheduler=address, progress=None)))
        sweep.start()
        table = ResultTable(out_path)
        deadline = time.monotonic() + 240                       # a liveness bound, not a figure
        while not table.rows() and time.monotonic() < deadline and sweep.is_alive():
            time.sleep(0.1)
        assert table.rows(), 'no run finished'
        os.killpg(workers[0].pid, signal.SIGKILL)               # the worker and its nanny
        workers[0].wait(timeout=30)
        sweep.join(timeout=300)
        assert not sweep.is_alive(), 'the sweep did not finish after a worker was killed'
        assert result['ran'] == 8 and result['errors'] == 0     # no run lost
        rows = table.rows()
        assert sorted(r['run_id'] for r in rows) == sorted(r['run_id'] for r in serial['rows'])
        _same(result['rows'], serial['rows'])
        again = run_sweep(parse_spec(SMALL), out_path, scheduler=address, progress=None)
        assert (again['ran'], again['skipped']) == (0, 8)
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=30)


# --- the summary ----------------------------------------------------------------------------
def _row(gains, p, seed, value):
    from umis_control.sweep.spec import _run_keys
    r = {k: v[0] for k, v in _run_keys().items()}
    r.update(gains=gains, perturbation_percent=float(p), perturbation_seed=seed, board_phases='',
             state='succeeded', reason='', max_x_deviation=value)
    r['run_id'] = f'{gains}{p}{seed}'
    return r


def test_summary_lines_and_the_paired_ratio_on_known_data():
    from umis_control.sweep.summary import format_summary, summarize
    rows = [_row(g, p, s, k * (1e-5 * p + 1e-6) * (1 + 0.1 * s))
            for g, k in (('hand_tuned', 1.0), ('response_time', 2.0))
            for p in (0, 10, 20) for s in (1, 2)]
    rows.append(dict(_row('hand_tuned', 50, 3, float('nan')), state='aborted', reason='aborted: tolerance'))
    s = summarize(rows)
    assert s['group_keys'] == ['gains'] and s['succeeded'] == 12
    assert s['not_succeeded'] == [('hand_tuned503', 'aborted', 'aborted: tolerance')]
    hand = s['groups'][0]
    assert hand['settings'] == {'gains': 'hand_tuned'} and hand['median_line']['r2'] == pytest.approx(1.0)
    assert hand['median_line']['slope_per_percent'] == pytest.approx(1e-5 * 1.15)
    assert s['slope_ratio']['ratio'] == pytest.approx(2.0)
    assert s['slope_ratio']['paired_median'] == pytest.approx(2.0)
    assert 'median ratio 2.00' in format_summary(s)


@pytest.mark.graph
def test_table_9_1_finding_on_a_small_grid(serial):
    """The finding the full sweeps/table_9_1.yaml makes (deviation linear in P, response-time
    gains about 1.9 times worse than hand-tuned), on 2 seeds x 2 perturbations."""
    from umis_control.sweep.summary import summarize
    s = summarize(serial['rows'])
    hand, response = (g for g in s['groups'])
    assert hand['settings'] == {'gains': 'hand_tuned'}
    for g in (hand, response):
        medians = [b[1] for b in g['by_perturbation']]
        assert 2.0 < medians[1] / medians[0] < 4.0          # 30 % against 10 %: about 3
    assert 1.6 < s['slope_ratio']['paired_median'] < 2.2

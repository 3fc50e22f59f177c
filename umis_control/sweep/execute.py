"""Running a sweep: on Dask (a local cluster of this machine's cores, or a scheduler given by
address), or serially in this process; the rows appended to the table as runs finish.

Resumable: the table is written row by row (CSV, flushed); a rerun reads it back and skips
the runs whose ``run_id`` is there with a result (a run that raised is written with state
``error`` and its reason, and is run again next time). A worker lost mid-run loses no run:
Dask's scheduler gives its tasks to another worker. Parquet output (``.parquet``) is written
from the same CSV journal at the end (it needs pyarrow).
"""
from __future__ import annotations

import csv
import logging
import math
import os
import sys
import time

from .runner import FIGURE_COLUMNS, run_one
from .spec import RUN_KEYS, check_runs, expand_runs

__all__ = ['ResultTable', 'run_sweep', 'SweepError']

_TEXT = {'config', 'move', 'law', 'gains', 'friction_compensation', 'board_phases', 'run_id',
         'state', 'reason', 'mode', 'host'}
_BOOL = {'friction', 'ideal_sensing'}
_INT = {'perturbation_seed'}


class SweepError(RuntimeError):
    """The sweep could not run (output, cluster): the message says what and where."""


def _parse(column: str, text: str):
    if column in _TEXT:
        return text
    if column in _BOOL:
        return text == 'True'
    if column in _INT:
        return int(text)
    return float(text) if text != '' else math.nan


class ResultTable:
    """The sweep's rows on disk: a CSV file appended as runs finish (the journal)."""

    def __init__(self, path: str):
        self.path = path
        self.parquet = path.endswith('.parquet')
        self.journal = path + '.journal.csv' if self.parquet else path
        if self.parquet:
            try:
                import pyarrow  # noqa: F401
            except ImportError:
                raise SweepError(f'{path}: Parquet output needs pyarrow (pip install pyarrow), '
                                 'or name a .csv file') from None
        self.columns = ['run_id', *[k for k in RUN_KEYS], 'mode', *FIGURE_COLUMNS, 'wall_s', 'host']

    def rows(self) -> list:
        if not os.path.exists(self.journal):
            return []
        with open(self.journal, newline='', encoding='utf-8') as f:
            reader = csv.DictReader(f)
            if reader.fieldnames != self.columns:
                raise SweepError(f'{self.journal}: not this sweep\'s table (its columns differ); '
                                 'name another output')
            return [{k: _parse(k, v) for k, v in r.items()} for r in reader]

    def done_ids(self) -> set:
        return {r['run_id'] for r in self.rows() if r['state'] != 'error'}

    def append(self, row: dict):
        new = not os.path.exists(self.journal)
        with open(self.journal, 'a', newline='', encoding='utf-8') as f:
            w = csv.DictWriter(f, fieldnames=self.columns)
            if new:
                w.writeheader()
            w.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})
            f.flush()
            os.fsync(f.fileno())

    def latest_rows(self) -> list:
        """One row per run: its last result (a run redone after an error replaces it)."""
        out = {}
        for r in self.rows():
            if r['run_id'] not in out or r['state'] != 'error':
                out[r['run_id']] = r
        return list(out.values())

    def finish(self):
        if self.parquet:
            import pyarrow as pa
            import pyarrow.parquet as pq
            rows = self.latest_rows()
            pq.write_table(pa.table({c: [r[c] for r in rows] for c in self.columns}), self.path)


class _Progress:
    def __init__(self, total: int, skipped: int, stream):
        self.total, self.skipped, self.done, self.stream = total, skipped, 0, stream
        self.t0 = time.monotonic()
        self.tty = hasattr(stream, 'isatty') and stream.isatty()

    def tick(self, row: dict):
        self.done += 1
        n = self.done + self.skipped
        elapsed = time.monotonic() - self.t0
        eta = elapsed / self.done * (self.total - n)
        bar = '#' * int(30 * n / self.total) + '-' * (30 - int(30 * n / self.total))
        line = (f'[{bar}] {n}/{self.total} runs, {elapsed:.0f} s, eta {eta:.0f} s: '
                f'{row["run_id"]} {row["state"]}')
        if self.tty:
            self.stream.write('\r' + line + ('\n' if n == self.total else ''))
        else:
            self.stream.write(line + '\n')
        self.stream.flush()


def _error_row(run: dict, graph: bool, exc: BaseException) -> dict:
    row = {k: v for k, v in run.items() if k != 'board_phases'}
    row['board_phases'] = ','.join(map(str, run['board_phases']))
    row['mode'] = 'graph' if graph else 'in_process'
    for c in FIGURE_COLUMNS:
        row[c] = math.nan
    row.update(state='error', reason=f'{type(exc).__name__}: {exc}', wall_s=math.nan, host='')
    return row


def _client(scheduler, workers):
    from dask.distributed import Client, LocalCluster
    if scheduler:
        try:
            return Client(scheduler, timeout=30), None
        except (OSError, TimeoutError) as exc:
            raise SweepError(f'scheduler {scheduler}: cannot connect ({exc})') from None
    cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                           processes=True, dashboard_address=None, silence_logs=logging.ERROR)
    return Client(cluster), cluster


def run_sweep(spec: dict, output: str, *, graph: bool = False, scheduler: str = '',
              workers: int = 0, serial: bool = False, progress=sys.stderr) -> dict:
    """Run every run of ``spec`` not already in ``output``; returns the counts and the rows
    (every run of the spec, this session's and earlier ones)."""
    runs = expand_runs(spec)
    check_runs(runs)
    graph = graph or spec.get('mode') == 'graph'
    table = ResultTable(output)
    done = table.done_ids()
    todo = [r for r in runs if r['run_id'] not in done]
    bar = _Progress(len(runs), len(runs) - len(todo), progress) if progress else None
    errors = 0

    def record(row):
        nonlocal errors
        errors += row['state'] == 'error'
        table.append(row)
        if bar:
            bar.tick(row)

    if todo and serial:
        for run in todo:
            try:
                record(run_one(run, graph))
            except Exception as exc:                          # reported in the table
                record(_error_row(run, graph, exc))
    elif todo:
        from dask.distributed import as_completed
        client, cluster = _client(scheduler, workers)
        try:
            futures = {client.submit(run_one, run, graph, key=f'umis-run-{run["run_id"]}',
                                     pure=False): run for run in todo}
            for future in as_completed(futures):
                try:
                    record(future.result())
                except Exception as exc:                      # the run's own error, reported
                    record(_error_row(futures[future], graph, exc))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    table.finish()
    by_id = {r['run_id']: r for r in table.latest_rows()}
    return {'runs': len(runs), 'skipped': len(runs) - len(todo), 'ran': len(todo),
            'errors': errors, 'rows': [by_id[r['run_id']] for r in runs if r['run_id'] in by_id],
            'output': output}

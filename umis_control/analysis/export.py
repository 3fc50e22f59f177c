"""CSV of chosen signals of a run, one row per controller cycle (the operator interface's export)."""
from __future__ import annotations

import csv

import numpy as np

__all__ = ['SIGNALS', 'export_csv']

# signal group -> (column prefix, how to get (K, n) values from a RunSignals)
SIGNALS = {
    'position': lambda r: r.q_measured,
    'desired': lambda r: r.q_desired,
    'velocity': lambda r: r.qd_measured,
    'error': lambda r: r.error,
    'error_rate': lambda r: r.error_rate,
    'effort': lambda r: r.effort,
}


def export_csv(run, path: str, signals=('position', 'desired', 'error', 'effort'),
               start: float = None, end: float = None) -> int:
    """Write ``time`` and ``<signal>_<joint>`` columns; returns the number of rows."""
    unknown = [s for s in signals if s not in SIGNALS and s != 'true_position']
    if unknown:
        raise ValueError(f'export: unknown signal(s) {unknown}; known: '
                         f'{sorted(list(SIGNALS) + ["true_position"])}')
    sel = np.ones(len(run.times), dtype=bool)
    if start is not None:
        sel &= run.times >= start
    if end is not None:
        sel &= run.times <= end
    names = run.joint_names or [f'joint_{i + 1}' for i in range(run.q_measured.shape[1])]
    columns, header = [run.times[sel][:, None]], ['time']
    for s in signals:
        if s == 'true_position':
            t_true, q_true = run.true_at_controller_times()
            if q_true is None:
                raise ValueError('export: true_position needs the plant joint states in the recording')
            idx = {int(round(x * 1e9)): i for i, x in enumerate(t_true)}
            vals = np.full((len(run.times), len(names)), np.nan)
            for k, x in enumerate(run.times):
                i = idx.get(int(round(x * 1e9)))
                if i is not None:
                    vals[k] = q_true[i]
        else:
            vals = SIGNALS[s](run)
        columns.append(vals[sel])
        header += [f'{s}_{n}' for n in names]
    table = np.hstack(columns)
    with open(path, 'x', newline='') as f:
        w = csv.writer(f)
        w.writerow(header)
        for row in table:
            w.writerow([f'{v:.9g}' for v in row])
    return len(table)

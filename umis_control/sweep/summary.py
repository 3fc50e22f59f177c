"""A sweep's table summarised: per group of settings (the seeds pooled), the figures' median
and worst; against the perturbation, a least-squares line per group and the ratio of slopes
(the question of table 9.1: how fast does each gains method lose accuracy as the model
drifts from the plant?); a plot of deviation against perturbation per group."""
from __future__ import annotations

import math
import os

import numpy as np

__all__ = ['summarize', 'format_summary', 'write_sweep_plots']

SEED_KEYS = ('perturbation_seed',)


def _varied(rows: list, keys) -> list:
    return [k for k in keys if len({repr(r[k]) for r in rows}) > 1]


def summarize(rows: list, figure: str = 'max_x_deviation') -> dict:
    """Groups by every varied setting but the seeds and the perturbation; per group the
    median and worst of ``figure`` per perturbation, and a line figure = a P + b with R^2."""
    from .spec import RUN_KEYS
    ok = [r for r in rows if r['state'] == 'succeeded' and math.isfinite(r[figure])]
    varied = _varied(ok, RUN_KEYS)
    group_keys = [k for k in varied if k not in SEED_KEYS and k != 'perturbation_percent']
    groups = {}
    for r in ok:
        groups.setdefault(tuple((k, r[k]) for k in group_keys), []).append(r)
    out = {'figure': figure, 'runs': len(rows), 'succeeded': len(ok),
           'not_succeeded': [(r['run_id'], r['state'], r['reason']) for r in rows
                             if r['state'] != 'succeeded'],
           'group_keys': group_keys, 'groups': []}
    for key, members in sorted(groups.items(), key=lambda kv: repr(kv[0])):
        p = np.array([m['perturbation_percent'] for m in members])
        y = np.array([m[figure] for m in members])
        g = {'settings': dict(key), 'runs': len(members), 'by_perturbation': []}
        for level in sorted(set(p.tolist())):
            at = y[p == level]
            g['by_perturbation'].append((level, float(np.median(at)), float(np.max(at)), len(at)))
        if len(set(p.tolist())) >= 2:
            g['line'] = _line(p, y)                            # every run
            levels = np.array([b[0] for b in g['by_perturbation']])
            g['median_line'] = _line(levels, np.array([b[1] for b in g['by_perturbation']]))
        out['groups'].append(g)
    lines = [g for g in out['groups'] if 'line' in g and g['line']['slope_per_percent'] > 0]
    if len(lines) >= 2:
        slopes = sorted(lines, key=lambda g: g['line']['slope_per_percent'])
        steep, flat = slopes[-1], slopes[0]
        out['slope_ratio'] = {'steepest': steep['settings'], 'flattest': flat['settings'],
                              'ratio': steep['line']['slope_per_percent']
                              / flat['line']['slope_per_percent'],
                              'paired_median': _paired_ratio(ok, steep['settings'], flat['settings'],
                                                             group_keys, figure)}
    return out


def _line(x: np.ndarray, y: np.ndarray) -> dict:
    """Least squares y = a x + b, and its R^2."""
    slope, intercept = np.polyfit(x, y, 1)
    ss = float(np.sum((y - y.mean()) ** 2))
    residual = float(np.sum((y - (slope * x + intercept)) ** 2))
    return {'slope_per_percent': float(slope), 'intercept': float(intercept),
            'r2': 1.0 - residual / ss if ss > 0 else 1.0}


def _paired_ratio(rows, a: dict, b: dict, group_keys, figure: str):
    """Median over runs alike in every other setting (same perturbation, same seed) of
    figure(a) / figure(b): the ratio without the seeds' spread."""
    from .spec import RUN_KEYS
    others = [k for k in RUN_KEYS if k not in group_keys]

    def index(settings):
        return {tuple(repr(r[k]) for k in others): r[figure] for r in rows
                if all(r[k] == v for k, v in settings.items())}
    ia, ib = index(a), index(b)
    ratios = [ia[k] / ib[k] for k in ia if k in ib and ib[k] > 0]
    return float(np.median(ratios)) if ratios else None


def format_summary(s: dict) -> str:
    lines = [f'{s["succeeded"]} of {s["runs"]} runs succeeded; {s["figure"]} per group '
             f'(varied: {", ".join(s["group_keys"]) or "nothing"}; seeds pooled)']
    for run_id, state, reason in s['not_succeeded']:
        lines.append(f'  run {run_id}: {state} {reason}')
    for g in s['groups']:
        name = ', '.join(f'{k}={v}' for k, v in g['settings'].items()) or 'all runs'
        lines.append(f'  {name} ({g["runs"]} runs)')
        for level, median, worst, n in g['by_perturbation']:
            lines.append(f'    P = {level:5.1f} %: median {median:.4g}, worst {worst:.4g} ({n} runs)')
        if 'line' in g:
            ln, md = g['line'], g['median_line']
            lines.append(f'    line through every run: {ln["slope_per_percent"]:.4g} per % + '
                         f'{ln["intercept"]:.4g}, R^2 {ln["r2"]:.3f}; through the medians: '
                         f'{md["slope_per_percent"]:.4g} per %, R^2 {md["r2"]:.4f}')
    if 'slope_ratio' in s:
        r = s['slope_ratio']
        paired = r['paired_median']
        lines.append(f'  {r["steepest"]} against {r["flattest"]}: slope ratio {r["ratio"]:.2f}'
                     + (f', run by run (same perturbation and seed) median ratio {paired:.2f}'
                        if paired is not None else ''))
    return '\n'.join(lines)


def write_sweep_plots(rows: list, summary: dict, directory: str) -> list:
    """``deviation_vs_perturbation.png``: the figure against P, one colour per group."""
    from umis_control.analysis.plots import _pyplot
    plt = _pyplot()
    os.makedirs(directory, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    keys = summary['group_keys']
    fig_name = summary['figure']
    for g in summary['groups']:
        members = [r for r in rows if r['state'] == 'succeeded'
                   and all(r[k] == v for k, v in g['settings'].items())]
        label = ', '.join(f'{v}' for v in g['settings'].values()) or 'runs'
        pts = ax.plot([r['perturbation_percent'] for r in members], [r[fig_name] for r in members],
                      'o', alpha=0.5, label=label)
        levels = [b[0] for b in g['by_perturbation']]
        ax.plot(levels, [b[1] for b in g['by_perturbation']], '-', color=pts[0].get_color())
    ax.set_xlabel('perturbation of masses and inertias (%)')
    ax.set_ylabel(f'{fig_name} (m)' if 'deviation' in fig_name else fig_name)
    ax.set_title(f'{fig_name} against perturbation' + (f' per {", ".join(keys)}' if keys else ''))
    ax.grid(True, alpha=0.3)
    ax.legend()
    path = os.path.join(directory, 'deviation_vs_perturbation.png')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]

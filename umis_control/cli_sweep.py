"""`umis sweep SPEC.yaml`: many runs over a grid or a random sample, on Dask, into one table."""
from __future__ import annotations

import json
import sys

__all__ = ['add_parser']


def cmd_sweep(args) -> int:
    from .sweep import expand_runs, load_spec
    from .sweep.execute import run_sweep
    from .sweep.summary import format_summary, summarize, write_sweep_plots
    spec = load_spec(args.spec)                    # a bad spec: exit 2 naming the key
    output = args.output or f'{spec["name"]}.csv'
    if args.dry_run:
        runs = expand_runs(spec)
        if args.json:
            print(json.dumps({'runs': len(runs), 'mode': spec['mode'] if not args.graph else 'graph',
                              'first': runs[0]}))
            return 0
        print(f'{len(runs)} runs ({spec["mode"] if not args.graph else "graph"}); first: '
              f'{json.dumps(runs[0])}')
        return 0
    result = run_sweep(spec, output, graph=args.graph, scheduler=args.scheduler,
                       workers=args.workers, serial=args.serial,
                       progress=None if args.quiet else sys.stderr)
    summary = summarize(result['rows'], args.figure)
    plots = write_sweep_plots(result['rows'], summary, args.plots) if args.plots else []
    if args.json:
        print(json.dumps({k: v for k, v in result.items() if k != 'rows'} | {'summary': summary,
                                                                             'plots': plots}))
    else:
        print(format_summary(summary))
        print(f'table: {output} ({result["ran"]} runs now, {result["skipped"]} already done, '
              f'{result["errors"]} failed)' + (f'; plots: {", ".join(plots)}' if plots else ''))
    return 1 if result['errors'] else 0


def add_parser(sub):
    p = sub.add_parser('sweep', help='many runs over a grid or a random sample of settings, '
                                     'on a Dask cluster, into one table')
    p.add_argument('spec', help='the sweep (YAML: fixed, grid, sample; example: sweeps/table_9_1.yaml, installed as share/umis/sweeps/)')
    p.add_argument('-o', '--output', default='', help='the table (.csv, or .parquet with pyarrow; '
                   'default: NAME.csv here); a rerun skips the runs already in it')
    p.add_argument('--graph', action='store_true', help='each run as the whole ROS graph on a '
                   'domain of its own (default: the in-process loop, bit for bit the lockstep graph)')
    p.add_argument('--scheduler', default='', metavar='tcp://HOST:8786',
                   help='an existing Dask scheduler (default: a local cluster of this machine)')
    p.add_argument('--workers', type=int, default=0, help='local cluster: worker processes '
                   '(default: one per core)')
    p.add_argument('--serial', action='store_true', help='no cluster: every run in this process')
    p.add_argument('--figure', default='max_x_deviation', help='the column the summary and the '
                   'plot show (default: max_x_deviation, table 9.1)')
    p.add_argument('--plots', default='', metavar='DIR', help='write the plot(s) into DIR (default: no plots)')
    p.add_argument('--dry-run', action='store_true', help='check the spec, count the runs, exit')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.add_argument('--json', action='store_true', help='the counts and the summary as JSON')
    p.set_defaults(func=cmd_sweep)

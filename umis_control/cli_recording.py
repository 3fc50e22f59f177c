"""`umis record`, `umis recover`, `umis replay`, `umis analyze`, `umis export`.

Bad input (a file that is not MCAP, a truncated file, an unknown topic or signal, a recording
without the topics an analysis needs) prints what was wrong and exits 2; nothing existing is
overwritten.
"""
from __future__ import annotations

import os
import sys

from umis_msgs_py.bag import RecordingError

__all__ = ['add_parsers', 'ProgressBar']


class ProgressBar:
    """A one-line bar on stderr (only on a terminal, or when asked)."""

    def __init__(self, label: str, enabled=None, width: int = 30):
        self.label, self.width = label, width
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self._last = -1

    def __call__(self, fraction: float):
        if not self.enabled:
            return
        pct = int(100 * min(1.0, max(0.0, fraction)))
        if pct == self._last:
            return
        self._last = pct
        n = self.width * pct // 100
        sys.stderr.write(f'\r{self.label} [{"#" * n}{"." * (self.width - n)}] {pct:3d}%')
        if pct >= 100:
            sys.stderr.write('\n')
        sys.stderr.flush()


def _ros_args(params):
    from .launcher import _ros_args as fmt
    return fmt(params)


def _print_json(obj):
    from .run import to_json
    print(to_json(obj))


# --- record --------------------------------------------------------------------------------
def cmd_record(args) -> int:
    from umis_sim import recorder_node
    output = args.output or recorder_node.default_output()
    for path in (output, args.report):
        if path and os.path.exists(path):
            raise RecordingError(f'{path}: exists already; choose another output (nothing was overwritten)')
    params = {'output': output, 'use_sim_time': not args.wall_time, 'compression': args.compression,
              'split_size_mb': args.split_size, 'split_duration': args.split_duration}
    if args.topics:
        params['topics'] = list(args.topics)
    if args.pattern:
        params['pattern'] = args.pattern
    if args.exclude:
        params['exclude'] = args.exclude
    if args.report:
        params['report'] = args.report
    from umis_sim.recording_session import RECORDER_PARAMETERS
    RECORDER_PARAMETERS.validate({k: v for k, v in params.items() if k != 'use_sim_time'})   # exit 2
    return recorder_node.main(args=['umis-record'] + _ros_args(params))


# --- recover -------------------------------------------------------------------------------
def cmd_recover(args) -> int:
    from umis_msgs_py.bag.recover import recover
    r = recover(args.file, args.output or '')
    if args.json:
        _print_json(r.__dict__)
        return 0
    state = 'the file was complete; ' if r.complete else ''
    print(f'{state}saved {r.messages} messages on {r.channels} topics, '
          f'{r.duration:.3f} s of log time ({r.start_ns * 1e-9:.3f} .. {r.end_ns * 1e-9:.3f} s), '
          f'into {r.output}')
    for lo, hi in r.skipped or ():
        print(f'damaged bytes {lo}..{hi} passed over (to the next chunk that reads whole)')
    if not r.complete and r.stopped_at != 'end of file':
        print(f'reading stopped: {r.stopped_at}')
    return 0


# --- replay --------------------------------------------------------------------------------
def cmd_replay(args) -> int:
    from umis_msgs_py.bag.reader import Recording
    from umis_sim import replay_node
    from umis_sim.replay import plan_replay
    rate = 0.0 if args.fast else args.rate
    with Recording(args.file) as rec:        # bad input fails here, before any node starts
        plan_replay(rec, args.topics or (), args.start, args.end, rate, not args.no_clock)
    params = {'file': args.file, 'rate': rate, 'clock': not args.no_clock, 'delay': args.delay,
              'wait_for_subscribers': args.wait_subscribers}
    if args.topics:
        params['topics'] = list(args.topics)
    if args.start is not None:
        params['start'] = args.start
    if args.end is not None:
        params['end'] = args.end
    from umis_sim.replay import REPLAY_PARAMETERS
    REPLAY_PARAMETERS.validate(params)          # ParameterError (exit 2) before the node starts
    return replay_node.main(args=['umis-replay'] + _ros_args(params))


# --- analyze -------------------------------------------------------------------------------
def _load(path, progress_flag):
    from .analysis.recording import load_run
    return load_run(path, ProgressBar(f'reading {os.path.basename(path)}',
                                      True if progress_flag else None))


def analysis_of(path: str, config=None, progress=False) -> dict:
    """The tables of every move of one recording (what `umis analyze --json` prints)."""
    from .analysis.recording import analyze_run
    from .model import load_model
    model = load_model(config)
    run = _load(path, progress)
    if not run.moves:
        raise RecordingError(f'{path}: the trajectory status holds no accepted move to analyse')
    return {'file': path, 'duration': run.duration, 'joint_names': run.joint_names,
            'moves': analyze_run(model, run), '_run': run, '_model': model}


def _print_tables(result: dict, label: str = ''):
    print(f"{label or result['file']}: {len(result['moves'])} move(s), {result['duration']:.2f} s recorded")
    for m in result['moves']:
        print(f"\nmove {m['goal_id']}: {m['state']}{' (' + m['reason'] + ')' if m['reason'] else ''}, "
              f"t = {m['start_time']:.4f} s, {m['duration']:g} s, {m['samples']} controller samples")
        if 'tables' not in m:
            print(f"  no tables: {m.get('error', '')}")
            continue
        t = m['tables']
        print('  Table 10.1  steady-state joint error')
        print('    axis  q0 (rad)  qf (rad)  dq (rad)   e_ss (rad)   rel %')
        for i in range(len(t['initial'])):
            print(f"    {i + 1:4d} {t['initial'][i]:9.4f} {t['final_desired'][i]:9.4f} "
                  f"{t['variation'][i]:9.4f} {t['steady_state_error'][i]:12.6f} "
                  + (f"{t['relative_error_percent'][i]:7.2f}" if t['relative_error_percent'][i] == t['relative_error_percent'][i]
                     else '    n/a'))
        print('  Table 10.2  steady-state tool error (Euler X-Y-Z rad, position m; angle: the '
              'rotation between the frames, rad)')
        print('    ' + '  '.join(f"{k} {v:+.5f}" for k, v in t['tool_steady_state_error'].items())
              + (f"  angle {t['rotation_steady_state_error']:.5f}" if 'rotation_steady_state_error' in t else ''))
        print('  Table 10.3  maximum joint tracking error (rad)')
        print('    ' + ' '.join(f'{v:9.5f}' for v in t['max_joint_error']))
        print('  Table 10.4  maximum tool tracking error (Euler X-Y-Z rad, position m; angle: the '
              'rotation between the frames, rad)')
        print('    ' + '  '.join(f"{k} {v:.5f}" for k, v in t['max_tool_error'].items())
              + (f"  angle {t['max_rotation_error']:.5f}" if 'max_rotation_error' in t else ''))
        if 'true_deviation' in m:
            d = m['true_deviation']
            print(f"  True tool deviation (plant): max X {d['x']:.3e} m, 3-D {d['norm']:.3e} m")


def _print_comparison(a: dict, b: dict, labels):
    ma = next((m for m in a['moves'] if 'tables' in m), None)
    mb = next((m for m in b['moves'] if 'tables' in m), None)
    if ma is None or mb is None:
        raise RecordingError('comparison: each recording needs a move with tables')
    ta, tb = ma['tables'], mb['tables']
    la, lb = labels
    w = max(10, len(la), len(lb))
    print(f'\nComparison, first analysable move of each: {la} | {lb}')
    for title, key in (('Table 10.1 steady-state joint error (rad)', 'steady_state_error'),
                       ('Table 10.2 steady-state tool error', 'tool_steady_state_error'),
                       ('Table 10.3 maximum joint tracking error (rad)', 'max_joint_error'),
                       ('Table 10.4 maximum tool tracking error', 'max_tool_error')):
        va, vb = ta[key], tb[key]
        rows = list(va) if isinstance(va, dict) else range(len(va))
        print(f"  {title}\n    {'coord' if isinstance(va, dict) else 'axis':5s}  {la:>{w}}  {lb:>{w}}")
        for r in rows:
            name = r if isinstance(va, dict) else r + 1
            print(f"    {name!s:>5}  {va[r]:{w}.5f}  {vb[r]:{w}.5f}")


def cmd_analyze(args) -> int:
    if len(args.files) > 2:
        raise RecordingError('analyze: give one recording, or two to compare')
    for f in args.files:
        if args.plots and os.path.abspath(args.plots) == os.path.abspath(f):
            raise RecordingError(f'--plots {args.plots}: that is the recording itself')
    results = [analysis_of(f, args.config, args.progress) for f in args.files]
    labels = args.labels or [os.path.splitext(os.path.basename(f))[0] for f in args.files]
    if len(labels) != len(results):
        raise RecordingError(f'--labels: give {len(results)} labels, got {len(labels)}')
    plots = {}
    if args.plots:
        from .analysis.plots import write_plots
        folders = [args.plots] if len(results) == 1 else [os.path.join(args.plots, x) for x in labels]
        if len(set(map(os.path.abspath, folders))) != len(folders):
            raise RecordingError(f'--plots: the runs\' figures would share {folders[0]} (labels '
                                 f'{", ".join(map(repr, labels))}); give --labels A B')
        for d in folders:                  # every folder checked before any figure is written
            if os.path.isdir(d) and any(n.endswith('.png') for n in os.listdir(d)) and not args.overwrite_plots:
                raise RecordingError(f'--plots {d}: holds PNG files already (add --overwrite-plots)')
        for res, label, d in zip(results, labels, folders):
            run, model = res['_run'], res['_model']
            move = next((m for m in run.moves), None)
            plots[label] = write_plots(model, run, d, move, label)
    public = [{k: v for k, v in r.items() if not k.startswith('_')} for r in results]
    if args.json:
        out = public[0] if len(public) == 1 else {'runs': dict(zip(labels, public))}
        if plots:
            out = dict(out, plots=plots)
        _print_json(out)
        return 0
    for r, label in zip(public, labels):
        _print_tables(r, label)
        print()
    if len(public) == 2:
        _print_comparison(public[0], public[1], labels)
    for label, paths in plots.items():
        print(f'plots of {label}: {", ".join(paths)}')
    return 0


# --- export --------------------------------------------------------------------------------
def cmd_export(args) -> int:
    from .analysis.export import SIGNALS, export_csv
    from .analysis.recording import load_run
    signals = [s.strip() for s in args.signals.split(',') if s.strip()]
    known = set(SIGNALS) | {'true_position'}
    bad = [s for s in signals if s not in known]
    if bad:
        raise RecordingError(f'--signals: unknown {", ".join(bad)}; known: {", ".join(sorted(known))}')
    if os.path.exists(args.output):
        raise RecordingError(f'{args.output}: exists already (nothing was overwritten)')
    run = load_run(args.file, ProgressBar(f'reading {os.path.basename(args.file)}',
                                          True if args.progress else None))
    try:
        rows = export_csv(run, args.output, signals, args.start, args.end)
    except ValueError as exc:
        if os.path.exists(args.output) and os.path.getsize(args.output) == 0:
            os.unlink(args.output)
        raise RecordingError(str(exc)) from None
    print(f'wrote {rows} rows of {", ".join(signals)} to {args.output}')
    return 0


def add_parsers(sub, finite_float):
    p = sub.add_parser('record', help='record the graph\'s topics into an MCAP file (Ctrl-C ends it)')
    p.add_argument('-o', '--output', default='', help='the .mcap file (default umis_<date>_<time>.mcap)')
    p.add_argument('--topics', nargs='+', default=None, help='only these topics (default: all)')
    p.add_argument('--pattern', default='', help='regular expression of topics to record (default: every topic)')
    p.add_argument('--exclude', default='', help='regular expression of topics not to record (default: none excluded)')
    p.add_argument('--compression', default='zstd', choices=['zstd', 'lz4', 'none'],
                   help='chunk compression')
    p.add_argument('--split-size', type=finite_float, default=0.0, help='new file past this many MB (default: 0, never)')
    p.add_argument('--split-duration', type=finite_float, default=0.0, help='new file every S s of log time (default: 0, never)')
    p.add_argument('--wall-time', action='store_true', help='log time from the wall clock, not /clock')
    p.add_argument('--report', default='', help='write the counts at exit to this JSON file (default: no report)')
    p.set_defaults(func=cmd_record)

    p = sub.add_parser('recover', help='rewrite a truncated recording into a valid MCAP file')
    p.add_argument('file', help='the truncated .mcap file (left untouched)')
    p.add_argument('-o', '--output', default='', help='default: <file>.recovered.mcap')
    p.add_argument('--json', action='store_true', help='print JSON for scripting')
    p.set_defaults(func=cmd_recover)

    p = sub.add_parser('replay', help='republish a recording on its topics, on its sim time')
    p.add_argument('file', help='the .mcap file')
    p.add_argument('--rate', type=finite_float, default=1.0, help='1 real speed, 2 twice as fast; 0 as fast as possible')
    p.add_argument('--fast', action='store_true', help='as fast as possible (--rate 0)')
    p.add_argument('--topics', nargs='+', default=None, help='only these topics (default: all)')
    p.add_argument('--start', type=finite_float, default=None,
                   help='s from the first message (default: the first message)')
    p.add_argument('--end', type=finite_float, default=None,
                   help='s from the first message (default: the last message)')
    p.add_argument('--no-clock', action='store_true', help='do not publish /clock')
    p.add_argument('--delay', type=finite_float, default=1.0, help='wall s for subscribers to match first')
    p.add_argument('--wait-subscribers', action='store_true',
                   help='first wait (up to 30 s) until every replayed topic has a subscriber; '
                        'the --delay after it lets the subscribers match back (a reader that has '
                        'not yet matched the replay drops what it sends)')
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser('analyze', help="the seed's tables 10.1-10.4 of a recording; two: side by side")
    p.add_argument('files', nargs='+', metavar='FILE', help='one recording, or two to compare')
    p.add_argument('--labels', nargs='+', default=None, help='names of the runs (default: file names)')
    p.add_argument('--plots', default='', metavar='DIR',
                   help='write the PNG figures into this directory (default: no figures)')
    p.add_argument('--overwrite-plots', action='store_true', help='replace existing PNG files')
    p.add_argument('--progress', action='store_true', help='progress bar even when not on a terminal')
    p.add_argument('--config', default=None,
                   help='robot description YAML (default: the shipped config/umis.yaml)')
    p.add_argument('--json', action='store_true', help='print JSON for scripting')
    p.set_defaults(func=cmd_analyze)

    p = sub.add_parser('export', help='CSV of chosen signals of a recording, one row per cycle')
    p.add_argument('file', help='the .mcap file')
    p.add_argument('-o', '--output', required=True, help='the .csv file (must not exist)')
    p.add_argument('--signals', default='position,desired,error,effort',
                   help='comma-separated: position, desired, velocity, error, error_rate, effort, true_position')
    p.add_argument('--start', type=finite_float, default=None,
                   help='from this sim time (s) (default: the first cycle)')
    p.add_argument('--end', type=finite_float, default=None,
                   help='to this sim time (s) (default: the last cycle)')
    p.add_argument('--progress', action='store_true', help='progress bar even when not on a terminal')
    p.set_defaults(func=cmd_export)

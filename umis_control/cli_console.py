"""`umis console`: the live console of a running graph (a web page on localhost)."""
from __future__ import annotations

import sys

__all__ = ['add_parser']

MAX_BUFFER_MB = 512


def cmd_console(args) -> int:
    from .cli import CliError
    from .console.page import ConsoleSettings, serve
    from .model import load_description
    load_description(args.config)                 # bad config: exit 2 before anything starts
    if not 0 < args.port < 65536:
        raise CliError(f'--port: expected 1..65535, got {args.port}')
    for name in ('window', 'refresh', 'buffer'):
        if not getattr(args, name) > 0:
            raise CliError(f'--{name}: expected a number > 0, got {getattr(args, name)}')
    if args.window > args.buffer:
        raise CliError(f'--window {args.window:g} s: longer than --buffer {args.buffer:g} s')
    from .console.core import row_width
    description = load_description(args.config)
    megabytes = args.buffer * description.control.rate * row_width(description.dof) * 8 / 1e6
    if megabytes > MAX_BUFFER_MB:            # the scope's buffer is allocated whole at start
        raise CliError(f'--buffer {args.buffer:g} s: {megabytes:.3g} MB of memory, more than '
                       f'{MAX_BUFFER_MB} MB')
    if args.max_points < 10:
        raise CliError(f'--max-points: expected at least 10, got {args.max_points}')
    settings = ConsoleSettings(port=args.port, config=args.config or '', window=args.window,
                               refresh=args.refresh, buffer_seconds=args.buffer,
                               max_points=args.max_points)
    print(f'[umis] console on http://127.0.0.1:{args.port}/ (Ctrl-C ends it); it joins the '
          'graph of this shell\'s ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE',
          file=sys.stderr, flush=True)
    serve(settings)
    return 0


def add_parser(sub, finite_float):
    from .console.page import DEFAULT_PORT, ConsoleSettings
    d = ConsoleSettings()
    p = sub.add_parser('console', help='the live console of a running graph: a web page on '
                                       'localhost (oscilloscope, arm, goals, status)')
    p.add_argument('--port', type=int, default=DEFAULT_PORT,
                   help=f'TCP port on 127.0.0.1 (default: {DEFAULT_PORT}); the page is served '
                        'on localhost only')
    p.add_argument('--window', type=finite_float, default=d.window,
                   help=f's of sim time the scope shows at start (default: {d.window:g})')
    p.add_argument('--refresh', type=finite_float, default=d.refresh,
                   help=f's of wall time between redraws of the scope (default: {d.refresh:g}); '
                        'the buffer keeps every controller cycle whatever the refresh')
    p.add_argument('--buffer', type=finite_float, default=d.buffer_seconds,
                   help=f's of controller cycles the scope keeps and exports (default: '
                        f'{d.buffer_seconds:g})')
    p.add_argument('--max-points', type=int, default=d.max_points,
                   help=f'samples drawn per channel, every k-th of the window (default: '
                        f'{d.max_points})')
    p.add_argument('--config', default=None,
                   help='robot description YAML (default: the shipped config/umis.yaml)')
    p.set_defaults(func=cmd_console)

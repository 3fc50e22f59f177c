"""`umis bridge`: the running graph's topics, live, on a Foxglove WebSocket server (localhost).

Joins the graph of the environment's ROS domain (``ROS_DOMAIN_ID``, ``--domain`` sets it) and
serves ws://localhost:PORT until Ctrl-C. A port in use or an unknown topic in ``--topics``:
the reason is printed and the exit code is 2.
"""
from __future__ import annotations

import argparse
import os

__all__ = ['add_parser', 'cmd_bridge']


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a port number: {text!r}') from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f'port {value}: must be in 0..65535')
    return value


def add_parser(sub):
    from umis_sim.foxglove_bridge import DEFAULT_HOST, DEFAULT_PORT
    p = sub.add_parser('bridge', help='Foxglove WebSocket bridge: the graph\'s topics live on '
                                      f'ws://localhost:{DEFAULT_PORT} (Ctrl-C ends it)')
    p.add_argument('--port', type=_port, default=DEFAULT_PORT,
                   help=f'TCP port of the WebSocket server (default: {DEFAULT_PORT}, as '
                        'foxglove_bridge; 0: any free one, printed)')
    p.add_argument('--host', default=DEFAULT_HOST,
                   help=f'address to bind (default: {DEFAULT_HOST}, this host only; 0.0.0.0 '
                        'opens it to the network)')
    p.add_argument('--topics', nargs='+', default=None, metavar='TOPIC',
                   help='only these topics (default: every topic of the graph, as it appears); '
                        'an unknown one is an error')
    p.add_argument('--domain', type=int, default=None, metavar='N',
                   help='ROS domain of the graph to join (default: ROS_DOMAIN_ID, else 0)')
    p.add_argument('--topic-wait', type=float, default=3.0, metavar='S',
                   help='seconds to wait for a listed topic that is not a name of the umis graph '
                        'to appear before calling it unknown (default: 3)')
    p.set_defaults(func=cmd_bridge)


def cmd_bridge(args) -> int:
    from .cli import CliError
    from .launcher import _ros_args
    from umis_sim.foxglove_bridge import BridgeError, check_topic_names, is_graph_topic
    if args.domain is not None:
        if not 0 <= args.domain <= 232:
            raise CliError(f'--domain {args.domain}: must be in 0..232')
        os.environ['ROS_DOMAIN_ID'] = str(args.domain)      # before rclpy's participant exists
    if not args.topic_wait >= 0:
        raise CliError(f'--topic-wait {args.topic_wait}: must be >= 0 s')
    params = {'host': args.host, 'port': args.port, 'topic_wait': float(args.topic_wait)}
    if args.topics:
        try:                 # names that are not the graph's are checked live by the node
            check_topic_names(args.topics, present=[t for t in args.topics if not is_graph_topic(t)])
        except BridgeError as exc:
            raise CliError(str(exc)) from None
        params['topics'] = list(args.topics)
    from umis_sim import bridge_node
    from umis_sim.foxglove_bridge import BRIDGE_PARAMETERS
    try:
        BRIDGE_PARAMETERS.validate(params)      # before the node starts
    except ValueError as exc:
        raise CliError(str(exc)) from None
    return bridge_node.main(args=['umis-bridge'] + _ros_args(params))

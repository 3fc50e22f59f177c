"""The Foxglove WebSocket bridge, ROS-free part: topics to Foxglove channels, log times, the server.

`umis bridge` (:mod:`umis_sim.bridge_node`) subscribes to the graph's topics and hands each
message's raw CDR bytes (what DDS delivers, the bytes ``rclpy.serialization.serialize_message``
makes) to :class:`FoxgloveBridge`, which publishes them on a channel of the foxglove-sdk
WebSocket server, as ``foxglove_bridge`` does on a full ROS install:

- one channel per topic, message encoding ``cdr``, schema name ``pkg/msg/Type``, schema
  encoding ``ros2msg``, schema data the full definition (the type's ``.msg`` text, then each
  dependency after a separator line: :func:`umis_msgs_py.bag.schema.message_definition`, the
  text the MCAP recorder stores);
- log time: the message's own instant when its first field is a ``std_msgs/Header`` or a
  ``builtin_interfaces/Time`` (``header.stamp``, or /clock's time: the graph stamps these
  with sim time), else the latest /clock the bridge received (sim time), else (no /clock
  seen yet) the wall clock. The server's time (the ``time`` capability) follows /clock, so
  Foxglove's playback bar shows sim time.

Nothing here imports ROS; the tests drive it in-process with a WebSocket client.
"""
from __future__ import annotations

import re
import threading
import time
from dataclasses import dataclass
from typing import Callable, Optional

from umis_msgs_py import names as N
from umis_msgs_py.bag.errors import DefinitionError
from umis_msgs_py.parameters import Parameter, ParameterSchema

__all__ = ['BRIDGE_PARAMETERS', 'BridgeError', 'ChannelSpec', 'FoxgloveBridge', 'DEFAULT_HOST',
           'DEFAULT_PORT', 'SUBPROTOCOL', 'LogClock', 'channel_spec', 'graph_topic_names',
           'is_graph_topic', 'check_topic_names']

DEFAULT_HOST = '127.0.0.1'
DEFAULT_PORT = 8765                 # foxglove_bridge's default: Foxglove's "open connection" one
# foxglove-sdk's server speaks the Foxglove WebSocket protocol under this subprotocol name (the
# same wire format as "foxglove.websocket.v1", which it refuses in the handshake: HTTP 400)
SUBPROTOCOL = 'foxglove.sdk.v1'
TIME_BROADCAST_NS = 10_000_000      # the server's time is sent at most every 10 ms of sim time

_BOARD_TOPIC = re.compile(r'^/umis/joint_board_[1-9]\d*/(state|drive)$')


class BridgeError(Exception):
    """The bridge cannot start or cannot bridge a topic (port taken, unknown topic, type)."""


def _topics_arg(values) -> Optional[str]:
    values = [v for v in values if v]
    bad = [t for t in values if not t.startswith('/')]
    return f'{bad[0]!r} is not an absolute topic name (start it with /)' if bad else None


BRIDGE_PARAMETERS = ParameterSchema(
    Parameter('host', DEFAULT_HOST, 'address the WebSocket server binds (127.0.0.1: this host only)'),
    Parameter('port', DEFAULT_PORT, 'TCP port of the WebSocket server (0: any free one, printed)',
              low=0, high=65535),
    Parameter('topics', [''], "topics to bridge ([''] : every topic of the graph, as they appear)",
              check=_topics_arg),
    Parameter('topic_wait', 3.0, 'wall seconds to wait at start-up for a listed topic that is '
              'not a name of the umis graph to appear', low=0.0),
    Parameter('discovery_period', 0.5, 'wall seconds between looks for new topics', low=0.01),
    Parameter('queue_depth', 200, 'history depth of each bridge subscription', low=1),
    Parameter('server_name', 'umis', 'server name shown by Foxglove'))


def graph_topic_names() -> list:
    """Every topic name of the umis graph (umis_msgs_py.names), board topics of axes 1..6."""
    out = sorted({v for k, v in vars(N).items()
                  if k.isupper() and isinstance(v, str) and v.startswith('/')})
    for axis in range(1, 7):
        out += [N.board_state_topic(axis), N.board_drive_topic(axis)]
    return out


def is_graph_topic(topic: str) -> bool:
    return topic in graph_topic_names() or bool(_BOARD_TOPIC.match(topic))


def check_topic_names(requested, present=()) -> list:
    """The requested topics, checked: absolute names, no repeats, each a name of the umis graph
    or one of ``present`` (the topics seen on the ROS graph). BridgeError names the first
    unknown topic and the closest known names."""
    import difflib
    seen, out = set(), []
    for topic in requested:
        if not topic.startswith('/'):
            raise BridgeError(f'topic {topic!r}: not an absolute topic name (start it with /)')
        if topic in seen:
            continue
        seen.add(topic)
        if not (is_graph_topic(topic) or topic in present):
            known = sorted(set(graph_topic_names()) | set(present))
            close = difflib.get_close_matches(topic, known, n=3, cutoff=0.6)
            hint = f'; did you mean {", ".join(close)}?' if close else ''
            raise BridgeError(f'topic {topic}: unknown (not a topic of the umis graph and not on '
                              f'the ROS graph){hint} Known topics: {", ".join(known)}')
        out.append(topic)
    return out


@dataclass(frozen=True)
class ChannelSpec:
    """What a topic becomes on the Foxglove server."""
    topic: str
    type_name: str                   # 'pkg/msg/Type'
    schema: str                      # the full ros2msg definition
    stamped: bool                    # log time = the message's own stamp (else the latest /clock)
    schema_encoding: str = 'ros2msg'
    message_encoding: str = 'cdr'

    @property
    def schema_name(self) -> str:
        return self.type_name

    @property
    def time_source(self) -> str:
        return 'header stamp' if self.stamped else 'latest /clock'


def channel_spec(topic: str, type_name: str) -> ChannelSpec:
    """The channel of ``topic`` of type ``type_name``; BridgeError if the type's definition
    cannot be found or read (the message naming the topic and the type)."""
    from umis_msgs_py.bag.schema import message_definition
    from umis_sim.recorder import stamp_kind
    try:
        definition = message_definition(type_name)
    except DefinitionError as exc:
        raise BridgeError(f'topic {topic}: {exc}') from None
    return ChannelSpec(topic, type_name, definition, stamp_kind(type_name, definition) == 'stamp')


class LogClock:
    """The log time of each message: its stamp when it has one, else the latest /clock
    (sim time), else the wall clock (no /clock seen yet)."""

    def __init__(self, wall: Callable[[], int] = time.time_ns):
        self.sim_ns: Optional[int] = None
        self._wall = wall

    def on_clock(self, data) -> Optional[int]:
        """A /clock message (raw CDR): the sim time it carries, or None if unreadable."""
        from umis_sim.recorder import stamp_ns
        ns = stamp_ns(data)
        if ns is not None:
            self.sim_ns = ns
        return ns

    def log_time(self, spec: ChannelSpec, data) -> int:
        if spec.stamped:
            from umis_sim.recorder import stamp_ns
            ns = stamp_ns(data)
            if ns is not None and ns >= 0:
                return ns
        return self.sim_ns if self.sim_ns is not None else self._wall()


class _Listener:
    """Counts the WebSocket subscriptions per topic (foxglove-sdk calls it from its threads)."""

    def __init__(self, on_change: Callable[[str, str, int], None]):
        self.lock = threading.Lock()
        self.by_topic: dict = {}
        self.clients: dict = {}          # client id -> number of its subscriptions
        self.on_change = on_change

    def on_subscribe(self, client, channel):
        with self.lock:
            self.by_topic[channel.topic] = self.by_topic.get(channel.topic, 0) + 1
            self.clients[client.id] = self.clients.get(client.id, 0) + 1
            n = self.by_topic[channel.topic]
        self.on_change('subscribed', channel.topic, n)

    def on_unsubscribe(self, client, channel):
        with self.lock:
            self.by_topic[channel.topic] = max(0, self.by_topic.get(channel.topic, 0) - 1)
            left = self.clients.get(client.id, 0) - 1
            if left > 0:
                self.clients[client.id] = left
            else:
                self.clients.pop(client.id, None)
            n = self.by_topic[channel.topic]
        self.on_change('unsubscribed', channel.topic, n)


class FoxgloveBridge:
    """A foxglove-sdk WebSocket server with one ``cdr``/``ros2msg`` channel per bridged topic.

    BridgeError if the port is taken or the address cannot be bound. :meth:`forward` takes a
    topic's raw CDR bytes; :meth:`on_clock` /clock's, for the log times and the server time.
    """

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, name: str = 'umis',
                 on_change: Callable[[str, str, int], None] = lambda what, topic, n: None,
                 wall: Callable[[], int] = time.time_ns):
        import foxglove
        from foxglove.websocket import Capability
        self.context = foxglove.Context()        # its own: nothing else logs to this server
        self.listener = _Listener(on_change)
        self.clock = LogClock(wall)
        self.channels: dict = {}                 # topic -> (ChannelSpec, foxglove.Channel)
        self._last_time_sent: Optional[int] = None
        try:
            self.server = foxglove.start_server(name=name, host=host, port=port,
                                                capabilities=[Capability.Time],
                                                server_listener=self.listener, context=self.context)
        except RuntimeError as exc:
            text = str(exc)
            if 'in use' in text:
                raise BridgeError(f'port {port} on {host}: already in use (another bridge or '
                                  f'foxglove_bridge?); choose another with --port') from None
            raise BridgeError(f'cannot start the WebSocket server on {host}:{port}: '
                              f'{text.removeprefix("FoxgloveError: ")}') from None
        self.host = host
        self.port = self.server.port

    @property
    def url(self) -> str:
        return f'ws://{"localhost" if self.host in ("127.0.0.1", "localhost") else self.host}:{self.port}'

    def add(self, spec: ChannelSpec):
        """Advertise ``spec``'s channel (once per topic); returns the foxglove Channel."""
        import foxglove
        if spec.topic in self.channels:
            return self.channels[spec.topic][1]
        channel = foxglove.Channel(
            spec.topic, message_encoding=spec.message_encoding, context=self.context,
            schema=foxglove.Schema(name=spec.schema_name, encoding=spec.schema_encoding,
                                   data=spec.schema.encode()))
        self.channels[spec.topic] = (spec, channel)
        return channel

    def forward(self, topic: str, data) -> Optional[int]:
        """Publish one message of ``topic`` (raw CDR); returns its log time (None: not sent,
        nobody subscribed)."""
        spec, channel = self.channels[topic]
        if not channel.has_sinks():
            return None
        log_time = self.clock.log_time(spec, data)
        channel.log(bytes(data), log_time=log_time)
        return log_time

    def on_clock(self, data):
        """A /clock message: the sim time for unstamped topics, and the server's time."""
        ns = self.clock.on_clock(data)
        if ns is None:
            return
        if self._last_time_sent is None or not 0 <= ns - self._last_time_sent < TIME_BROADCAST_NS:
            self._last_time_sent = ns
            self.server.broadcast_time(ns)

    def subscriptions(self) -> dict:
        """{topic: number of WebSocket subscriptions}, topics with any."""
        with self.listener.lock:
            return {t: n for t, n in self.listener.by_topic.items() if n}

    def client_count(self) -> int:
        """Clients with at least one subscription."""
        with self.listener.lock:
            return len(self.listener.clients)

    def stop(self):
        for _, channel in self.channels.values():
            channel.close()
        self.server.stop()

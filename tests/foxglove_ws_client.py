"""A minimal Foxglove WebSocket protocol client (the `websockets` package), for the tests.

Speaks the protocol's v1 wire format: JSON text frames (serverInfo, advertise, subscribe) and
binary frames (opcode 1: message data = subscription id u32, log time u64, payload; opcode 2:
the server's time u64), all little-endian. foxglove-sdk names the subprotocol
``foxglove.sdk.v1`` (same frames as ``foxglove.websocket.v1``, whose name it refuses); the
client offers both and records which one the server chose.
"""
import asyncio
import json
import struct
import threading
import time

import websockets

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']
MESSAGE_DATA, TIME = 1, 2


def parse_binary(frame: bytes):
    """('message', subscription id, log time ns, payload) or ('time', ns)."""
    op = frame[0]
    if op == MESSAGE_DATA:
        sub_id, log_time = struct.unpack_from('<IQ', frame, 1)
        return ('message', sub_id, log_time, bytes(frame[13:]))
    if op == TIME:
        return ('time', struct.unpack_from('<Q', frame, 1)[0])
    return ('unknown', op)


class Session:
    """What one connection saw: server info, advertised channels, samples per topic."""

    def __init__(self):
        self.subprotocol = None
        self.server_info = None
        self.channels = {}           # topic -> advertised channel dict
        self.samples = {}            # topic -> [(log time ns, payload)]
        self.times = []              # the server's time messages (ns)
        self.error = None


async def _run(url, topics, session, stop: threading.Event, subscribed: threading.Event,
               advertise_timeout: float):
    async with websockets.connect(url, subprotocols=SUBPROTOCOLS, max_size=None) as ws:
        session.subprotocol = ws.subprotocol
        deadline = time.monotonic() + advertise_timeout
        sub_topics = {}
        while not all(t in session.channels for t in topics):
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f'not advertised within {advertise_timeout} s: '
                                   f'{[t for t in topics if t not in session.channels]}; '
                                   f'advertised: {sorted(session.channels)}')
            frame = await asyncio.wait_for(ws.recv(), left)
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get('op') == 'serverInfo':
                    session.server_info = msg
                elif msg.get('op') == 'advertise':
                    for ch in msg['channels']:
                        session.channels[ch['topic']] = ch
        subs = []
        for k, topic in enumerate(topics, start=1):
            sub_topics[k] = topic
            session.samples[topic] = []
            subs.append({'id': k, 'channelId': session.channels[topic]['id']})
        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))
        subscribed.set()
        while not stop.is_set():
            try:
                frame = await asyncio.wait_for(ws.recv(), 0.2)
            except asyncio.TimeoutError:
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get('op') == 'advertise':
                    for ch in msg['channels']:
                        session.channels[ch['topic']] = ch
                continue
            parsed = parse_binary(frame)
            if parsed[0] == 'message':
                session.samples[sub_topics[parsed[1]]].append((parsed[2], parsed[3]))
            elif parsed[0] == 'time':
                session.times.append(parsed[1])


class ClientThread:
    """Connect, wait for ``topics`` to be advertised, subscribe, collect until :meth:`stop`."""

    def __init__(self, url, topics, advertise_timeout: float = 30.0):
        self.session = Session()
        self._stop = threading.Event()
        self.subscribed = threading.Event()
        self.thread = threading.Thread(target=self._main, args=(url, list(topics), advertise_timeout),
                                       daemon=True)
        self.thread.start()

    def _main(self, url, topics, advertise_timeout):
        try:
            asyncio.run(_run(url, topics, self.session, self._stop, self.subscribed, advertise_timeout))
        except Exception as exc:            # reported by stop()
            self.session.error = exc
            self.subscribed.set()

    def wait_subscribed(self, timeout: float = 40.0):
        assert self.subscribed.wait(timeout), 'the client did not subscribe'
        if self.session.error is not None:
            raise self.session.error

    def stop(self, timeout: float = 10.0) -> Session:
        self._stop.set()
        self.thread.join(timeout)
        if self.session.error is not None:
            raise self.session.error
        return self.session

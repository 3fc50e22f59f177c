"""Isolated graphs: a run-private ROS domain and localhost-only discovery (no ROS imports).

Jazzy's default is the whole subnet on domain 0: two graphs started with the defaults on one
host (or one network) see each other's topics, and each node takes the other's goals and
clocks. ``umis up``, ``umis demo`` and ``umis faults`` therefore start their nodes with

- ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (``--network`` or ``UMIS_NETWORK=1``: SUBNET), and
- a domain id of their own: ``--domain N`` / ``UMIS_DOMAIN_ID``, or the first free one of
  :data:`AUTO_DOMAINS`. A domain is free when no DDS participant on this host has bound its
  first unicast discovery port (7410 + 250 d, RTPS's port mapping) and no other ``umis`` run
  holds its lock file; the lock is held for the run's whole life, so two runs started at the
  same instant cannot pick the same domain.
"""
from __future__ import annotations

import errno
import fcntl
import os
import socket
import tempfile
from dataclasses import dataclass
from typing import Optional

__all__ = ['AUTO_DOMAINS', 'DomainLease', 'IsolationError', 'isolated_environment',
           'discovery_port']

AUTO_DOMAINS = range(100, 200)     # the test suite uses 30..99 and 200..232
MAX_DOMAIN = 232                   # RTPS port mapping: larger ids overflow the UDP port range


class IsolationError(RuntimeError):
    """No domain could be had (all busy, or the one asked for is taken)."""


def discovery_port(domain: int, participant: int = 0) -> int:
    """The unicast metatraffic port of a participant (RTPS 2.x default port mapping)."""
    return 7400 + 250 * domain + 10 + 2 * participant


def _port_free(port: int) -> bool:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(('0.0.0.0', port))
        return True
    except OSError as exc:
        if exc.errno == errno.EADDRINUSE:
            return False
        raise
    finally:
        s.close()


@dataclass
class DomainLease:
    """A domain held by this process; :meth:`release` (or exit) frees it."""
    domain: int
    network: bool
    _lock: Optional[object] = None

    def release(self):
        if self._lock is not None:
            try:
                fcntl.flock(self._lock, fcntl.LOCK_UN)
            finally:
                self._lock.close()
                self._lock = None

    def describe(self) -> str:
        rng = 'SUBNET' if self.network else 'LOCALHOST'
        return (f'ROS domain {self.domain}, {"network" if self.network else "localhost-only"} '
                f'discovery (join it with ROS_DOMAIN_ID={self.domain} '
                f'ROS_AUTOMATIC_DISCOVERY_RANGE={rng})')


def _try_lock(domain: int):
    path = os.path.join(tempfile.gettempdir(), f'umis-ros-domain-{domain}.lock')
    f = open(path, 'a+')
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        return None
    return f


def lease_domain(domain: Optional[int] = None, network: bool = False,
                 candidates=AUTO_DOMAINS) -> DomainLease:
    """Hold ``domain`` (checked free), or the first free one of ``candidates`` (in order;
    default :data:`AUTO_DOMAINS`)."""
    if domain is not None:
        if not 0 <= domain <= MAX_DOMAIN:
            raise IsolationError(f'domain {domain}: must be in 0..{MAX_DOMAIN}')
        lock = _try_lock(domain)
        if lock is None:
            raise IsolationError(f'domain {domain}: another umis run holds it')
        return DomainLease(domain, network, lock)     # asked for: others may be there on purpose
    for d in candidates:
        lock = _try_lock(d)
        if lock is None:
            continue
        if _port_free(discovery_port(d)):
            return DomainLease(d, network, lock)
        fcntl.flock(lock, fcntl.LOCK_UN)
        lock.close()
    where = (f'{candidates.start}..{candidates.stop - 1}' if isinstance(candidates, range)
             else ', '.join(map(str, candidates)))
    raise IsolationError(f'no free ROS domain in {where} '
                         '(every one has a participant or another umis run)')


def isolated_environment(base: dict, domain: Optional[int] = None,
                         network: Optional[bool] = None) -> tuple:
    """(environment for the graph's processes, :class:`DomainLease`).

    ``domain``/``network`` None: from ``UMIS_DOMAIN_ID`` / ``UMIS_NETWORK`` of ``base``.
    """
    if domain is None and base.get('UMIS_DOMAIN_ID', '').strip():
        text = base['UMIS_DOMAIN_ID'].strip()
        try:
            domain = int(text)
        except ValueError:
            raise IsolationError(f'UMIS_DOMAIN_ID={text!r}: not an integer') from None
    if network is None:
        network = base.get('UMIS_NETWORK', '').strip().lower() in ('1', 'true', 'yes', 'on')
    lease = lease_domain(domain, network)
    env = dict(base)
    env['ROS_DOMAIN_ID'] = str(lease.domain)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET' if network else 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)      # deprecated in Jazzy (a warning per node)
    if not network:
        env.pop('ROS_STATIC_PEERS', None)
    return env, lease

"""Run-private ROS domains and localhost discovery for the graphs `umis` starts (no ROS)."""
import socket

import pytest

from umis_msgs_py import isolation
from umis_msgs_py.isolation import IsolationError, discovery_port, isolated_environment, lease_domain


def test_two_leases_get_two_domains_and_release_frees_them():
    a = lease_domain()
    b = lease_domain()
    try:
        assert a.domain != b.domain
        assert a.domain in isolation.AUTO_DOMAINS and b.domain in isolation.AUTO_DOMAINS
    finally:
        a.release()
        b.release()
    c = lease_domain()
    try:
        assert c.domain == min(a.domain, b.domain)      # the first free one again
    finally:
        c.release()


def test_a_domain_with_a_participant_on_this_host_is_skipped():
    first = lease_domain()
    d = first.domain
    first.release()
    # a DDS participant of another program binds the domain's first discovery port
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(('0.0.0.0', discovery_port(d)))
    try:
        lease = lease_domain()
        try:
            assert lease.domain != d
        finally:
            lease.release()
    finally:
        sock.close()


def test_an_explicit_domain_held_by_another_run_is_refused():
    held = lease_domain()
    try:
        with pytest.raises(IsolationError, match=f'domain {held.domain}: another umis run holds it'):
            lease_domain(held.domain)
    finally:
        held.release()
    with pytest.raises(IsolationError, match='must be in 0..232'):
        lease_domain(400)


def test_environment_is_localhost_only_unless_asked():
    base = {'ROS_DOMAIN_ID': '0', 'ROS_LOCALHOST_ONLY': '1', 'ROS_STATIC_PEERS': '10.1.2.3', 'PATH': '/bin'}
    env, lease = isolated_environment(base)
    try:
        assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
        assert env['ROS_DOMAIN_ID'] == str(lease.domain) != '0'
        assert 'ROS_LOCALHOST_ONLY' not in env and 'ROS_STATIC_PEERS' not in env
        assert env['PATH'] == '/bin'
        assert f'ROS_DOMAIN_ID={lease.domain}' in lease.describe()
    finally:
        lease.release()
    env, lease = isolated_environment(dict(base, UMIS_NETWORK='1', UMIS_DOMAIN_ID='231'))
    try:
        assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET' and env['ROS_DOMAIN_ID'] == '231'
    finally:
        lease.release()
    with pytest.raises(IsolationError, match="UMIS_DOMAIN_ID='x'"):
        isolated_environment(dict(base, UMIS_DOMAIN_ID='x'))

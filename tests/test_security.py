"""DDS Security with the PyPI wheels: their Fast DDS has no security plugins (README).

The test starts one ROS process with security enabled and a keystore; it must fail with Fast
DDS's own message. If the wheels ever ship the plugins, this fails and the secure mode of the
hostile-input issue becomes buildable.
"""
import os
import subprocess
import sys

import pytest

from conftest import ros_test_env

pytestmark = pytest.mark.graph

PROBE = """
import rclpy
rclpy.init(args=['--ros-args', '--enclave', '/umis'])
try:
    rclpy.create_node('security_probe')
except Exception as exc:
    print('ERROR', exc)
else:
    print('CREATED')
"""


def test_fast_dds_of_the_wheels_has_no_security_libraries(tmp_path):
    enclave = tmp_path / 'keystore' / 'enclaves' / 'umis'
    enclave.mkdir(parents=True)
    for name in ('identity_ca.cert.pem', 'cert.pem', 'key.pem', 'permissions_ca.cert.pem',
                 'governance.p7s', 'permissions.p7s'):
        (enclave / name).write_text('placeholder\n')
    env = dict(ros_test_env(), ROS_SECURITY_ENABLE='true', ROS_SECURITY_STRATEGY='Enforce',
               ROS_SECURITY_KEYSTORE=str(tmp_path / 'keystore'))
    out = subprocess.run([sys.executable, '-c', PROBE], env=env, capture_output=True, text=True,
                         timeout=60)
    text = out.stdout + out.stderr
    assert 'CREATED' not in out.stdout
    assert "doesn't have the security libraries" in text, text[-2000:]

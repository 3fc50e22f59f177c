"""Shared fixtures: the UMIS model, its URDF in pybullet, an isolated ROS environment."""
import os
import random
import tempfile

import numpy as np
import pytest

from umis_control.model import load_model
from umis_control.model.urdf import write_urdf

# Golden vectors of seed 001 (section 3.4, tables 8.1 and 10.1).
POSE_3_90 = (-0.5890, 0.0280, 0.6390, -1.0070, -1.5190, -2.6140)
JOINTS_3_91 = np.array([2.9677, 2.0966, -1.0120, -0.2599, 2.6127, 1.7645])
END_POSE_8_1 = (-0.7890, 0.0280, 0.6390, -1.0070, -1.5190, -2.6140)
END_JOINTS_10_1 = np.array([3.0355, 1.6388, -0.6859, -0.1032, 2.4934, 1.6193])


@pytest.fixture(scope='session')
def model():
    return load_model()


@pytest.fixture
def rng():
    return np.random.default_rng(20091)


def random_configuration(model, rng, margin=0.0):
    lo, hi = model.lower_limits + margin, model.upper_limits - margin
    return rng.uniform(lo, hi)


@pytest.fixture(scope='module')
def bullet(model):
    """(pybullet client, body id) of the generated URDF, torque-free, gravity as the model."""
    import pybullet
    with tempfile.TemporaryDirectory() as tmp:
        path = write_urdf(model.description, os.path.join(tmp, 'umis.urdf'))
        client = pybullet.connect(pybullet.DIRECT)
        try:
            pybullet.setGravity(*model.gravity, physicsClientId=client)
            body = pybullet.loadURDF(str(path), useFixedBase=True,
                                     flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
                                     physicsClientId=client)
            yield client, body
        finally:
            pybullet.disconnect(client)


def ros_test_env():
    """Environment for a test's ROS processes: own domain, localhost-only discovery."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(random.Random(os.getpid()).randint(30, 99))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_LOCALHOST_ONLY'] = '1'
    env['RMW_IMPLEMENTATION'] = 'rmw_fastrtps_cpp'
    env.pop('ROS_STATIC_PEERS', None)
    return env

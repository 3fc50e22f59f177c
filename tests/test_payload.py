"""A payload at the tool point in the model (controller, planner) against pybullet's plant."""
import os
import tempfile

import numpy as np
import pytest

from umis_control.model import inverse_dynamics, load_description, mass_matrix
from umis_control.model.payload import with_payload
from umis_control.model.robot import RobotModel
from umis_control.model.urdf import write_urdf


@pytest.mark.parametrize('mass', [2.5, 14.0])
def test_payload_model_agrees_with_pybullet_carrying_the_point_mass(mass, rng):
    import pybullet
    description = load_description()
    model = RobotModel.from_description(with_payload(description, mass))
    with tempfile.TemporaryDirectory() as tmp:
        path = write_urdf(description, os.path.join(tmp, 'umis.urdf'), payload_mass=mass)
        client = pybullet.connect(pybullet.DIRECT)
        try:
            pybullet.setGravity(*model.gravity, physicsClientId=client)
            body = pybullet.loadURDF(str(path), useFixedBase=True,
                                     flags=pybullet.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
            for _ in range(50):
                q, qd, qdd = rng.uniform(-np.pi, np.pi, 6), rng.uniform(-2, 2, 6), rng.uniform(-5, 5, 6)
                ref = pybullet.calculateInverseDynamics(body, q.tolist(), qd.tolist(), qdd.tolist(),
                                                        physicsClientId=client)
                assert inverse_dynamics(model, q, qd, qdd) == pytest.approx(ref, rel=1e-7, abs=1e-7)
                M_ref = pybullet.calculateMassMatrix(body, q.tolist(), physicsClientId=client)
                assert np.allclose(mass_matrix(model, q), M_ref, rtol=1e-8, atol=1e-9)
        finally:
            pybullet.disconnect(client)


def test_no_payload_is_the_description_itself_and_bad_masses_are_refused():
    d = load_description()
    assert with_payload(d, 0.0) is d
    for bad in (-1.0, float('nan'), float('inf')):
        with pytest.raises(ValueError, match='payload_mass'):
            with_payload(d, bad)
    with pytest.raises(ValueError, match='peak payload'):
        with_payload(d, 30.0)           # 29 kg peak, section 2.2

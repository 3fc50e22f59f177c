"""Exceptions of the robot model. One base class, precise subclasses."""


class ModelError(Exception):
    """Base class of every error raised by :mod:`umis_control.model`."""


class DescriptionError(ModelError):
    """The robot description file is invalid. Names the file and the key."""

    def __init__(self, source: str, key: str, message: str):
        self.source = source
        self.key = key
        self.reason = message
        super().__init__(f'{source}: {key}: {message}')


class KinematicsError(ModelError):
    """Base class of the kinematic failures (IK, singularities)."""


class UnreachablePoseError(KinematicsError):
    """The pose has no real inverse-kinematics solution (outside the work space)."""


class JointLimitError(KinematicsError):
    """The pose has solutions, but none inside the joint limits.

    ``solutions`` holds every real solution found, each outside at least one limit.
    """

    def __init__(self, message: str, solutions=()):
        self.solutions = tuple(solutions)
        super().__init__(message)


class SingularityError(KinematicsError):
    """A computation would divide by a vanishing determinant.

    ``kind`` is ``'wrist'`` (theta_5 near 0, eq. 4.33) or ``'arm'`` (det J11 near 0, eq. 4.34).
    """

    def __init__(self, message: str, kind: str, measure: float):
        self.kind = kind
        self.measure = measure
        super().__init__(message)


class NotDecoupledError(ModelError):
    """The arm is not decoupled (no spherical wrist, or a_1 != 0): no closed-form IK."""

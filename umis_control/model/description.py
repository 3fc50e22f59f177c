"""The robot description: loading and validating the robot's YAML file.

Everything the model, the URDF generator, the plant and the boards know about a robot comes
from one :class:`RobotDescription`, loaded by :func:`load_description`. Loading validates the
whole file at once (:mod:`description_schema`) and raises :class:`DescriptionError` naming
the file and the key. The records themselves are in :mod:`description_records`.
"""
from __future__ import annotations

from pathlib import Path

from .description_records import (DH, ControlSettings, Drive, Friction, Joint, JointLimits, Link,
                                  Motor, NamedMove, Payload, RobotDescription,
                                  SingularityThresholds, Tool)
from .description_schema import SCHEMA_VERSION, parse_description
from .errors import DescriptionError
from .yaml_file import YamlFileError, load_yaml_file

__all__ = [
    'DH', 'JointLimits', 'Motor', 'Drive', 'Friction', 'Joint', 'Link', 'Tool', 'Payload',
    'SingularityThresholds', 'ControlSettings', 'NamedMove', 'RobotDescription',
    'load_description', 'parse_description', 'default_description_path',
    'shipped_description_path', 'SCHEMA_VERSION',
]


def default_description_path() -> Path:
    """The UMIS description shipped with the package (``config/umis.yaml``)."""
    return shipped_description_path('umis')


def shipped_description_path(name: str) -> Path:
    """A description shipped with the package: ``config/<name>.yaml`` (umis, enp)."""
    here = Path(__file__).resolve()
    candidates = [here.parents[2] / 'config' / f'{name}.yaml']
    try:  # installed with colcon or pip: <prefix>/share/umis/config/<name>.yaml
        import sys
        candidates.append(Path(sys.prefix) / 'share' / 'umis' / 'config' / f'{name}.yaml')
    except Exception:  # pragma: no cover
        pass
    for path in candidates:
        if path.is_file():
            return path
    return candidates[0]


def load_description(path=None) -> RobotDescription:
    """Load and validate a robot description file. ``None`` loads the shipped UMIS file."""
    path = Path(path) if path is not None else default_description_path()
    source = str(path)
    try:
        data = load_yaml_file(path, 'robot description')
    except YamlFileError as exc:
        raise DescriptionError(source, '<file>', exc.message) from None
    return parse_description(data, source)

"""The robot description: loading and validating the robot's YAML file.

Everything the model, the URDF generator, the plant and the boards know about a robot comes
from one :class:`RobotDescription`, loaded by :func:`load_description`. Loading validates the
whole file at once (:mod:`description_schema`) and raises :class:`DescriptionError` naming
the file and the key. The records themselves are in :mod:`description_records`.
"""
from __future__ import annotations

import sys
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
    'load_description', 'parse_description', 'default_description_path', 'package_data_path',
    'shipped_description_path', 'SCHEMA_VERSION',
]


PACKAGE = 'umis'          # the ament/colcon package name: <prefix>/share/umis


def _share_candidates() -> list:
    """Where the package's data (``config/``, ``sweeps/``) may be, first found wins:

    1. the source tree next to this code (a checkout, ``pip install -e``, ``colcon build
       --symlink-install``): ``<repo>/config``;
    2. the prefix this code is installed under (``colcon build``: ``install/umis``; ``pip
       install .`` into a virtual environment): ``<prefix>/share/umis``, found by walking up
       from ``<prefix>/lib/python3.X/site-packages/umis_control/model``, so code and data
       come from the same install;
    3. the ament index (``AMENT_PREFIX_PATH``, which ``install/setup.bash`` sets), when
       ``ament_index_python`` is importable;
    4. ``sys.prefix/share/umis``.
    """
    here = Path(__file__).resolve()
    candidates = [here.parents[2]]
    candidates += [ancestor / 'share' / PACKAGE for ancestor in here.parents[3:7]]
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory(PACKAGE)))
    except (ImportError, LookupError, ValueError, OSError):   # no index, or umis not in it
        pass
    candidates.append(Path(sys.prefix) / 'share' / PACKAGE)
    return candidates


def package_data_path(relative: str) -> Path:
    """The shipped file ``relative`` (e.g. ``'config/umis.yaml'``, ``'sweeps/table_9_1.yaml'``)
    from the first place of :func:`_share_candidates` that has it; the first candidate's path
    if none has (loading it then fails naming that path)."""
    candidates = [root / relative for root in _share_candidates()]
    for path in candidates:
        if path.is_file():
            return path
    return candidates[0]


def default_description_path() -> Path:
    """The UMIS description shipped with the package (``config/umis.yaml``; installed as
    ``share/umis/config/umis.yaml``)."""
    return package_data_path('config/umis.yaml')


def shipped_description_path(name: str) -> Path:
    """A description shipped with the package: ``config/<name>.yaml`` (umis, enp)."""
    return package_data_path(f'config/{name}.yaml')


def load_description(path=None) -> RobotDescription:
    """Load and validate a robot description file. ``None`` loads the shipped UMIS file."""
    if path is None:
        path = default_description_path()
        if not path.is_file():
            searched = ', '.join(str(root / 'config') for root in _share_candidates())
            raise DescriptionError(str(path), '<file>', 'the shipped description is not '
                                   f'installed (searched {searched}); give --config FILE')
    if str(path) == '':            # Path('') is '.': the message would name the folder
        raise DescriptionError("''", '<file>', 'an empty path; give a robot description file')
    path = Path(path)
    source = str(path) if str(path).strip() == str(path) else repr(str(path))   # ' ' seen
    try:
        data = load_yaml_file(path, 'robot description')
    except YamlFileError as exc:
        raise DescriptionError(source, '<file>', exc.message) from None
    return parse_description(data, source)

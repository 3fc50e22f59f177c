"""Message definitions and type hashes as rosbag2 stores them (ros2msg encoding).

The ``.msg`` files and the ``<Type>.json`` type descriptions are installed under
``share/<pkg>/msg/`` of every ROS prefix: the entries of ``AMENT_PREFIX_PATH`` (full ROS
installs, colcon workspaces) and the Python environment's prefix (the PyPI wheels, which do
not set ``AMENT_PREFIX_PATH``). The ``.msg`` text is parsed by :mod:`.msgdef` (the parser the
decoder uses too). An unknown type or an unreadable definition: DefinitionError.
"""
from __future__ import annotations

import json
import os
import re
import sys
from functools import lru_cache
from pathlib import Path

from .errors import DefinitionError
from .msgdef import PRIMITIVE_TYPES, SEPARATOR, complex_types, parse_fields

__all__ = ['PRIMITIVE_TYPES', 'share_directories', 'definition_file', 'message_definition',
           'type_hash', 'field_types', 'SEPARATOR']

_TYPE_NAME = re.compile(r'^([A-Za-z_][A-Za-z0-9_]*)/msg/([A-Za-z_][A-Za-z0-9_]*)$')


def share_directories() -> list:
    """Every ``share`` directory to look in, in priority order, existing ones only."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes += [sys.prefix, sys.base_prefix]
    out, seen = [], set()
    for p in prefixes:
        d = Path(p) / 'share'
        if d.is_dir() and d not in seen:
            seen.add(d)
            out.append(d)
    return out


def _split(type_name: str):
    m = _TYPE_NAME.match(type_name)
    if not m:
        raise DefinitionError(f"message type {type_name!r}: expected the form 'pkg/msg/Type'")
    return m.group(1), m.group(2)


@lru_cache(maxsize=None)
def definition_file(type_name: str) -> Path:
    pkg, name = _split(type_name)
    for share in share_directories():
        f = share / pkg / 'msg' / f'{name}.msg'
        if f.is_file():
            return f
    raise DefinitionError(f'message type {type_name}: no {pkg}/msg/{name}.msg under '
                          f'{", ".join(str(s) for s in share_directories()) or "(no share directory)"}')


def field_types(text: str, package: str, *, where: str = '') -> list:
    """The complex field types of a .msg text, as 'pkg/msg/Type' (in order, with repeats)."""
    return complex_types(parse_fields(text, package, where=where))


@lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """The full definition rosbag2 writes: the type's .msg, then every dependency once.

    Dependencies follow depth-first, each as ``"\\n" + "=" * 80 + "\\nMSG: pkg/Type\\n" +
    text``; texts always end with a newline before the next separator.
    """
    pkg, _ = _split(type_name)
    root = definition_file(type_name).read_text()
    parts = [root if root.endswith('\n') else root + '\n']
    seen = {type_name}

    def visit(text, package, where):
        for dep in field_types(text, package, where=where):
            if dep in seen:
                continue
            seen.add(dep)
            dep_pkg, dep_name = _split(dep)
            dep_text = definition_file(dep).read_text()
            if not dep_text.endswith('\n'):
                dep_text += '\n'
            parts.append(f'{SEPARATOR}\nMSG: {dep_pkg}/{dep_name}\n{dep_text}')
            visit(dep_text, dep_pkg, dep)

    visit(root, pkg, type_name)
    return ''.join(parts)


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """``RIHS01_<64 hex>`` from the type's installed description (empty if none is found)."""
    f = definition_file(type_name).with_suffix('.json')
    try:
        data = json.loads(f.read_text())
    except (OSError, ValueError):
        return ''
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == type_name:
            return entry.get('hash_string', '')
    return ''

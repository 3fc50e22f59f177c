"""The one parser of ros2msg definition text: a ``.msg`` file, or the full definition a
recording stores (the type's text, then each dependency after a separator line).

:func:`parse_fields` reads one ``.msg`` text into its fields; :func:`parse_definitions` reads
a stored full definition into every type's fields. :mod:`.schema` uses the first to collect
the dependencies it writes, :mod:`.cdr` the second to decode; both therefore agree on every
field's name, type and array kind.
"""
from __future__ import annotations

import re
from typing import NamedTuple

from .errors import DefinitionError

__all__ = ['Field', 'PRIMITIVE_TYPES', 'SEPARATOR', 'parse_fields', 'parse_definitions',
           'complex_types']

PRIMITIVE_TYPES = frozenset({'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8',
                             'int16', 'uint16', 'int32', 'uint32', 'int64', 'uint64',
                             'string', 'wstring'})
SEPARATOR = '=' * 80
_ARRAY = re.compile(r'^(.*)\[(<=)?(\d*)\]$')
_BOUND = re.compile(r'<=\d+$')


class Field(NamedTuple):
    """One field: ``type`` a primitive or ``'pkg/msg/Type'``; ``array`` None (one value),
    -1 (a sequence, bounded or not) or the length of a fixed array."""
    name: str
    type: str
    array: int | None


def _full_name(base: str, package: str) -> str:
    """A field's type as written in a .msg (``Header``, ``Time``, ``pkg/Type``) in the
    ``pkg/msg/Type`` form; primitives unchanged."""
    if base in PRIMITIVE_TYPES:
        return base
    if base == 'Header':
        return 'std_msgs/msg/Header'
    if '/' in base:
        pkg, _, name = base.rpartition('/')
        return f'{pkg.split("/")[0]}/msg/{name}'
    return f'{package}/msg/{base}'


def parse_fields(text: str, package: str, *, where: str = '') -> list:
    """The fields of one ``.msg`` text, in order, constants left out.

    ``package`` resolves the type names without one; ``where`` (a type name) prefixes the
    error message. DefinitionError on a line that is neither a field nor a constant.
    """
    fields = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) < 2:
            raise DefinitionError(f'{where or package}: cannot read the field line {line!r} '
                                  f'(expected "TYPE NAME")')
        if '=' in parts[1] or (len(parts) > 2 and parts[2].startswith('=')):
            continue                    # a constant (TYPE NAME=value): always primitive
        ftype, array = parts[0], None
        m = _ARRAY.match(ftype)
        if m:
            ftype = m.group(1)
            array = -1 if (m.group(2) or not m.group(3)) else int(m.group(3))
        elif '[' in ftype:
            raise DefinitionError(f'{where or package}: cannot read the array type {parts[0]!r} '
                                  f'(expected T[], T[N] or T[<=N])')
        fields.append(Field(parts[1], _full_name(_BOUND.sub('', ftype), package), array))
    return fields


def complex_types(fields) -> list:
    """The ``pkg/msg/Type`` of the non-primitive fields, in order, with repeats."""
    return [f.type for f in fields if f.type not in PRIMITIVE_TYPES]


def parse_definitions(root_type: str, text: str) -> dict:
    """{'pkg/msg/Type': [Field]} for the root type and every dependency of a full definition.

    DefinitionError if a section lacks its ``MSG:`` line, a line cannot be read, or a nested
    type has no section.
    """
    out = {}
    for i, sec in enumerate(text.split('\n' + SEPARATOR + '\n')):
        lines = sec.splitlines()
        if i == 0:
            type_name = root_type
        else:
            head = lines.pop(0).strip() if lines else ''
            if not head.startswith('MSG: '):
                raise DefinitionError(f'{root_type}: definition section {i} lacks its MSG: line')
            pkg, _, name = head[5:].strip().rpartition('/')
            type_name = f'{pkg.split("/")[0]}/msg/{name}'
        out[type_name] = parse_fields('\n'.join(lines), type_name.split('/')[0], where=type_name)
    for fields in out.values():
        for ftype in complex_types(fields):
            if ftype not in out:
                raise DefinitionError(f'{root_type}: the definition lacks the nested type {ftype}')
    return out

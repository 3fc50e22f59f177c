"""Reading a YAML file a user hands us, with bounds: a regular file of at most 1 MiB, nesting
at most 64 deep, no key twice in one mapping (YAML's "last wins" would hide a typo or an
edit gone wrong). Errors are :class:`YamlFileError` (a ValueError) naming the file, the line
and what is wrong; nothing is read without bound (``/dev/zero``, a 2000-deep nesting)."""
from __future__ import annotations

from pathlib import Path

import yaml

__all__ = ['YamlFileError', 'load_yaml_file', 'MAX_BYTES', 'MAX_DEPTH']

MAX_BYTES = 1 << 20
MAX_DEPTH = 64


class YamlFileError(ValueError):
    def __init__(self, path, message: str):
        self.path, self.message = str(path), message
        super().__init__(f'{path}: {message}')


class _UniqueKeyLoader(yaml.SafeLoader):
    """The safe loader, refusing a key given twice in one mapping."""

    def construct_mapping(self, node, deep=False):
        seen = {}
        for key_node, _ in node.value:
            if key_node.tag == 'tag:yaml.org,2002:merge':
                continue                 # `<<: *anchor`: its keys may be overridden here
            key = self.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                continue                 # the base class reports an unhashable key
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f'key {key!r} is given twice (lines {seen[key] + 1} and '
                    f'{key_node.start_mark.line + 1}): one of them is a mistake', key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep)


def _check_depth(text: str, path):
    depth = 0
    for event in yaml.parse(text, Loader=yaml.SafeLoader):      # the parser does not recurse
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                raise YamlFileError(path, f'nested more than {MAX_DEPTH} levels deep (line '
                                          f'{event.start_mark.line + 1}): not a description')
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1


def load_yaml_file(path, what: str = 'file'):
    """The data of a YAML file, read within the bounds above."""
    path = Path(path)
    try:
        st = path.stat()
    except OSError as exc:
        raise YamlFileError(path, f'cannot be read: {exc.strerror}') from None
    if not path.is_file():
        raise YamlFileError(path, f'is not a regular file (a {what} is a YAML file)')
    if st.st_size > MAX_BYTES:
        raise YamlFileError(path, f'is {st.st_size} bytes, more than {MAX_BYTES} (a {what} is '
                                  'a few kilobytes)')
    try:
        with open(path, 'rb') as f:
            raw = f.read(MAX_BYTES + 1)
    except OSError as exc:
        raise YamlFileError(path, f'cannot be read: {exc.strerror}') from None
    if len(raw) > MAX_BYTES:
        raise YamlFileError(path, f'is more than {MAX_BYTES} bytes')
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError:
        raise YamlFileError(path, 'is not UTF-8 text') from None
    try:
        _check_depth(text, path)
        return yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.MarkedYAMLError as exc:
        where = f' (line {exc.problem_mark.line + 1})' if exc.problem_mark is not None else ''
        raise YamlFileError(path, f'is not valid YAML: {exc.problem}{where}') from None
    except yaml.YAMLError as exc:
        raise YamlFileError(path, f'is not valid YAML: {exc}') from None
    except RecursionError:
        raise YamlFileError(path, 'is nested too deeply to read') from None

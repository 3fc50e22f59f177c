"""A CDR (XCDR1, little endian) decoder driven by the ros2msg definition stored in a file.

As Foxglove and ``mcap_ros2`` do, the definition text alone says how to read a message.
:meth:`Decoder.decode` gives nested dicts; :meth:`Decoder.columns` reads many messages of one
topic at once: messages whose bytes outside their numbers equal the first message's share
its layout, and their numbers are taken with NumPy views (the analysis of long files).
The definition text is parsed by :mod:`.msgdef` (DefinitionError); bytes that do not match
it raise ReaderError.
"""
from __future__ import annotations

import struct

import numpy as np

from .errors import DefinitionError, ReaderError
from .msgdef import parse_definitions

__all__ = ['Decoder']

_NUMERIC = {'bool': '?', 'byte': 'u1', 'char': 'u1', 'uint8': 'u1', 'int8': 'i1',
            'int16': '<i2', 'uint16': '<u2', 'int32': '<i4', 'uint32': '<u4',
            'int64': '<i8', 'uint64': '<u8', 'float32': '<f4', 'float64': '<f8'}
_SIZE = {k: np.dtype(v).itemsize for k, v in _NUMERIC.items()}
_U32 = struct.Struct('<I')


class Decoder:
    """Decode the messages of one type from its stored definition."""

    def __init__(self, type_name: str, definition: str):
        self.type_name = type_name
        self.types = parse_definitions(type_name, definition)
        if type_name not in self.types:
            raise DefinitionError(f'{type_name}: not in its own definition')

    # --- one message ---------------------------------------------------------------------
    def decode(self, data) -> dict:
        return self._decode(data, None)

    def _decode(self, data, leaves):
        buf = memoryview(data)
        if len(buf) < 4:
            raise ReaderError(f'{self.type_name}: a message of {len(buf)} bytes is shorter than '
                              f'its 4-byte CDR header')
        if buf[1] != 1:
            raise ReaderError(f'{self.type_name}: only little-endian CDR is read '
                              f'(encapsulation {bytes(buf[:2]).hex()})')
        try:
            value, _ = self._read(self.type_name, buf, 4, leaves, '')
        except (struct.error, IndexError, ValueError) as exc:
            raise ReaderError(f'{self.type_name}: a message does not match its definition ({exc})') from None
        return value

    def _read(self, type_name, buf, pos, leaves, path):
        out = {}
        for name, ftype, array in self.types[type_name]:
            p = f'{path}.{name}' if path else name
            if array is None:
                out[name], pos = self._read_one(ftype, buf, pos, leaves, p)
                continue
            if array < 0:
                pos += (-(pos - 4)) % 4
                count = _U32.unpack_from(buf, pos)[0]
                if leaves is not None:
                    leaves.append((f'{p}#count', pos, 'uint32', 1, None))
                pos += 4
            else:
                count = array
            if ftype in _NUMERIC:
                size = _SIZE[ftype]
                if count:                       # Fast CDR aligns only non-empty sequences
                    pos += (-(pos - 4)) % size
                end = pos + count * size
                if end > len(buf):
                    raise ValueError(f'{p}: {count} elements run past the end')
                out[name] = np.frombuffer(buf[pos:end], dtype=_NUMERIC[ftype]).copy()
                if leaves is not None:
                    leaves.append((p, pos, ftype, count, True))
                pos = end
            else:
                items = []
                for k in range(count):
                    v, pos = self._read_one(ftype, buf, pos, leaves, f'{p}[{k}]')
                    items.append(v)
                out[name] = items
        return out, pos

    def _read_one(self, ftype, buf, pos, leaves, path):
        if ftype in _NUMERIC:
            size = _SIZE[ftype]
            pos += (-(pos - 4)) % size
            if pos + size > len(buf):
                raise ValueError(f'{path}: past the end')
            v = np.frombuffer(buf[pos:pos + size], dtype=_NUMERIC[ftype])[0].item()
            if leaves is not None:
                leaves.append((path, pos, ftype, 1, False))
            return v, pos + size
        if ftype == 'string':
            pos += (-(pos - 4)) % 4
            n = _U32.unpack_from(buf, pos)[0]
            pos += 4
            if pos + n > len(buf):
                raise ValueError(f'{path}: a string runs past the end')
            s = bytes(buf[pos:pos + n]).rstrip(b'\0').decode('utf-8', 'replace')
            if leaves is not None:
                leaves.append((f'{path}#string', pos - 4, 'uint8', n + 4, None))
            return s, pos + n
        if ftype == 'wstring':
            raise ReaderError(f'{self.type_name}: wstring fields are not supported ({path})')
        return self._read(ftype, buf, pos, leaves, path)

    # --- many messages at once -----------------------------------------------------------
    def columns(self, rows: np.ndarray) -> dict:
        """Numbers of ``n`` same-length messages (``rows``: (n, L) uint8) as arrays by path.

        Returns {path: array (n,) or (n, count)} for every numeric field, plus the decoded
        first message under ``'_first'``. Messages whose layout differs are decoded one by one.
        """
        rows = np.ascontiguousarray(rows, dtype=np.uint8)
        n, length = rows.shape
        found = []
        first = self._decode(rows[0].tobytes(), found)
        # structure (sequence lengths, string bytes) decides the layout; padding is noise
        constant = np.zeros(length, dtype=bool)
        for _, off, ftype, count, is_array in found:
            if is_array is None:
                constant[off:off + count * _SIZE[ftype]] = True
        leaves = [leaf for leaf in found if leaf[4] is not None]
        same = (rows[:, constant] == rows[0, constant]).all(axis=1)
        out = {'_first': first}
        for path, off, ftype, count, is_array in leaves:
            size = _SIZE[ftype]
            block = rows[:, off:off + count * size].copy()
            col = block.view(_NUMERIC[ftype]).reshape(n, count)
            out[path] = col if is_array else col[:, 0]
        for i in np.flatnonzero(~same):           # other layout: one by one
            row_leaves = []
            self._decode(rows[i].tobytes(), row_leaves)
            by_path = {p: (o, f, c) for p, o, f, c, a in row_leaves if a is not None}
            for path, _, ftype, count, is_array in leaves:
                if path not in by_path or by_path[path][2] != count:
                    raise ReaderError(f'{self.type_name}: field {path} changes shape between '
                                      f'messages; read them one by one')
                o = by_path[path][0]
                v = rows[i, o:o + count * _SIZE[ftype]].copy().view(_NUMERIC[ftype])
                out[path][i] = v if is_array else v[0]
        return out

"""A small protobuf reader for the messages of an MCAP file, driven by the FileDescriptorSet
each protobuf schema carries (no ``protobuf`` package): enough for Foxglove's RawImage and
CameraCalibration.  Malformed bytes raise :class:`DecodeError`."""
from __future__ import annotations

import struct


class DecodeError(ValueError):
    """The bytes are not a message of the schema."""


def _varint(buf: bytes, i: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        if i >= len(buf) or shift > 63:
            raise DecodeError("a varint runs past the end of the message")
        byte = buf[i]
        i += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if byte < 0x80:
            return value, i


_WIDTH = {1: 8, 5: 4}


def wire_fields(buf: bytes):
    """Yield (field number, wire type, value) of a serialized message: an int for a varint,
    bytes otherwise."""
    i = 0
    while i < len(buf):
        key, i = _varint(buf, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, i = _varint(buf, i)
        else:
            if wire not in (2, *_WIDTH):
                raise DecodeError(f"wire type {wire} (field {number}) is not read")
            size, i = _varint(buf, i) if wire == 2 else (_WIDTH[wire], i)
            value, i = buf[i:i + size], i + size
        if i > len(buf):
            raise DecodeError(f"field {number} runs past the end of the message")
        yield number, wire, value


# FieldDescriptorProto.type -> struct format of fixed-width scalars
_FIXED = {1: "d", 2: "f", 6: "Q", 7: "I", 15: "i", 16: "q"}


class Schema:
    """The message types of one FileDescriptorSet: ``decode(type name, bytes) -> dict``."""

    def __init__(self, descriptor_set: bytes):
        self.types: dict[str, dict[int, tuple]] = {}
        for number, _, file in wire_fields(descriptor_set):
            if number != 1:
                continue
            items = list(wire_fields(file))
            package = next((v.decode() for n, _, v in items if n == 2), "")
            for n, _, message in items:
                if n == 4:
                    self._add(message, package)

    def _add(self, message: bytes, scope: str) -> None:
        items = list(wire_fields(message))
        name = next(v.decode() for n, _, v in items if n == 1)
        full = f"{scope}.{name}" if scope else name
        fields = {}
        for n, _, v in items:
            if n == 2:                       # FieldDescriptorProto: name 1, number 3, label 4, type 5, type_name 6
                f = {k: val for k, _, val in wire_fields(v)}
                fields[f[3]] = (f[1].decode(), f.get(5), f.get(4) == 3, f.get(6, b"").decode().lstrip("."))
            elif n == 3:
                self._add(v, full)
        self.types[full] = fields

    def decode(self, type_name: str, buf: bytes) -> dict:
        """The message as a dict (repeated fields as lists, nested messages as dicts)."""
        if type_name not in self.types:
            raise DecodeError(f"the schema has no message type {type_name}")
        fields, out = self.types[type_name], {}
        for number, wire, raw in wire_fields(buf):
            if number not in fields:
                continue
            name, kind, repeated, sub = fields[number]
            if kind in _FIXED:
                fmt = "<" + _FIXED[kind]
                size = struct.calcsize(fmt)
                if len(raw) % size:
                    raise DecodeError(f"field {name} has {len(raw)} bytes, not a multiple of {size}")
                values = [v[0] for v in struct.iter_unpack(fmt, raw)]
            elif kind == 9:
                values = [bytes(raw).decode("utf-8", "replace")]
            elif kind == 12:
                values = [bytes(raw)]
            elif kind == 11:
                values = [self.decode(sub, raw)]
            elif wire == 0:
                values = [raw]
            else:                            # packed varints
                values, i = [], 0
                while i < len(raw):
                    v, i = _varint(raw, i)
                    values.append(v)
            if repeated:
                out.setdefault(name, []).extend(values)
            elif values:
                out[name] = values[-1]
        return out


__all__ = ["DecodeError", "Schema", "wire_fields"]

"""Tiny, byte-exact writers of PX4 ULog and ArduPilot DataFlash files, for the import tests.

Both formats are documented by their projects; only what a small valid file needs is here.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

# -- ULog ---------------------------------------------------------------------------
_ULOG_MAGIC = b"ULog\x01\x12\x35"
_ULOG_TYPES = {"uint64_t": "Q", "float": "f", "uint8_t": "B", "int32_t": "i", "double": "d"}


def _ulog_msg(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


def write_ulog(
    path: Path, topics: dict[str, dict[str, np.ndarray]], types: dict | None = None
) -> Path:
    """Write a ULog file. ``topics``: name -> {field: values}; ``timestamp`` (us) first.

    Array fields are given as ``name[i]`` keys and written as ``float[n] name``.
    """
    types = types or {}
    out = bytearray(_ULOG_MAGIC + b"\x01" + struct.pack("<Q", 0))
    out += _ulog_msg(b"B", bytes(16) + bytes(24))  # flag bits: no flags, no appended data
    layouts = {}
    for name, fields in topics.items():
        decl, order = ["uint64_t timestamp"], ["timestamp"]
        arrays: dict[str, int] = {}
        for key in fields:
            if key == "timestamp":
                continue
            if "[" in key:
                base = key.split("[")[0]
                arrays[base] = arrays.get(base, 0) + 1
            else:
                decl.append(f"{types.get(key, 'float')} {key}")
                order.append(key)
        for base, count in arrays.items():
            decl.append(f"float[{count}] {base}")
            order += [f"{base}[{i}]" for i in range(count)]
        out += _ulog_msg(b"F", f"{name}:{';'.join(decl)};".encode())
        layouts[name] = order
    key = b"char[8] sys_name"
    out += _ulog_msg(b"I", bytes([len(key)]) + key + b"cotsuav\x00")
    for msg_id, name in enumerate(topics):
        out += _ulog_msg(b"A", struct.pack("<BH", 0, msg_id) + name.encode())
    rows = []
    for msg_id, (name, fields) in enumerate(topics.items()):
        order = layouts[name]
        fmt = "<H" + "".join(
            "Q" if f == "timestamp" else _ULOG_TYPES.get(types.get(f, "float"), "f") for f in order
        )
        for i in range(len(fields["timestamp"])):
            values = [
                int(fields[f][i])
                if f == "timestamp" or types.get(f, "float") not in ("float", "double")
                else float(fields[f][i])
                for f in order
            ]
            rows.append(
                (
                    int(fields["timestamp"][i]),
                    msg_id,
                    _ulog_msg(b"D", struct.pack(fmt, msg_id, *values)),
                )
            )
    for _, _, data in sorted(rows, key=lambda r: (r[0], r[1])):
        out += data
    path.write_bytes(bytes(out))
    return path


# -- DataFlash ------------------------------------------------------------------------
_DF_STRUCT = {"Q": "Q", "f": "f", "B": "B", "b": "b", "h": "h", "H": "H", "i": "i", "I": "I"}
_DF_STRUCT |= {"n": "4s", "N": "16s", "Z": "64s"}


class DataFlashWriter:
    """Collect messages, then :meth:`write` a ``.bin`` file (FMT records first)."""

    def __init__(self) -> None:
        self._types: dict[str, tuple[int, str, list[str]]] = {}
        self._rows: list[tuple[int, bytes]] = []

    def define(self, name: str, fmt: str, columns: str) -> None:
        self._types[name] = (129 + len(self._types), fmt, columns.split(","))

    def add(self, name: str, **values: float) -> None:
        msg_id, fmt, cols = self._types[name]
        packed = struct.pack(
            "<" + "".join(_DF_STRUCT[c] for c in fmt),
            *[_df_value(values[c], f) for c, f in zip(cols, fmt, strict=True)],
        )
        self._rows.append((int(values["TimeUS"]), bytes([0xA3, 0x95, msg_id]) + packed))

    def write(self, path: Path) -> Path:
        out = bytearray()
        out += self._fmt(128, 89, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")
        for name, (msg_id, fmt, cols) in self._types.items():
            length = 3 + struct.calcsize("<" + "".join(_DF_STRUCT[c] for c in fmt))
            out += self._fmt(msg_id, length, name, fmt, ",".join(cols))
        for _, row in sorted(self._rows, key=lambda r: r[0]):
            out += row
        path.write_bytes(bytes(out))
        return path

    @staticmethod
    def _fmt(msg_id: int, length: int, name: str, fmt: str, cols: str) -> bytes:
        return bytes([0xA3, 0x95, 128]) + struct.pack(
            "<BB4s16s64s", msg_id, length, name.encode(), fmt.encode(), cols.encode()
        )


def _df_value(value: object, kind: str) -> object:
    if kind in "nNZ":
        return str(value).encode()
    return int(value) if kind in "QBbhHiI" else float(value)  # type: ignore[arg-type]

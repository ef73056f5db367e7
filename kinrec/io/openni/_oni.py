"""ONI recording files: the fix that lets Debian's ONI-file driver play a recording of a device
without a cropping property (``make_oni_playable``)."""

from __future__ import annotations

import struct
from pathlib import Path

from kinrec.errors import InputError

# ----------------------------------------------------------------------------- ONI files

_ONI_HEADER = 24  # "NI10", version, max timestamp, max node id
_RECORD_HEADER = 28  # "NIR\0", type, node id, fields size, payload size, undo position
_RECORD_INT_PROPERTY, _RECORD_GENERAL_PROPERTY, _RECORD_END = 3, 6, 11


def make_oni_playable(path: str | Path) -> bool:
    """Add a "cropping off" property to each stream of an ``.oni`` file that lacks one.

    Debian's ONI-file driver (OpenNI2 2.2.0.33) delivers no frame of a stream without the property;
    the recorder writes it only for devices that support cropping. The property overwrites, in
    place and at the same size, the stream's ``xnSupportedPixelFormats`` record (an OpenNI 1 field
    the OpenNI2 player ignores), so no offset in the file moves. Returns whether the file changed.
    """
    path = Path(path)
    with open(path, "r+b") as fh:
        data = fh.read()
        if data[:4] != b"NI10":
            raise InputError("not an ONI recording (no NI10 header)", path)
        pos = _ONI_HEADER
        props: dict[int, dict[bytes, tuple[int, int]]] = {}
        while pos + _RECORD_HEADER <= len(data):
            magic, rtype, node, fields, payload = struct.unpack_from("<4sIIII", data, pos)
            if magic != b"NIR\0" or rtype == _RECORD_END:
                break
            if rtype in (_RECORD_INT_PROPERTY, _RECORD_GENERAL_PROPERTY):
                (name_len,) = struct.unpack_from("<I", data, pos + _RECORD_HEADER)
                name = data[pos + _RECORD_HEADER + 4:pos + _RECORD_HEADER + 4 + name_len].split(b"\0")[0]
                props.setdefault(node, {}).setdefault(name, (pos, fields + payload))
            pos += fields + payload
        changed = False
        # XnCropping: XnBool enabled, uint16 x offset, y offset, x size, y size (12 bytes).
        value = struct.pack("<iHHHH", 0, 0, 0, 0, 0)
        for node_props in props.values():
            if b"xnCropping" in node_props or b"xnSupportedPixelFormats" not in node_props:
                continue
            where, size = node_props[b"xnSupportedPixelFormats"]
            name_len = size - _RECORD_HEADER - 4 - 4 - len(value)
            if name_len < len(b"xnCropping") + 1:
                continue
            body = struct.pack("<I", name_len) + b"xnCropping".ljust(name_len, b"\0")
            body += struct.pack("<I", len(value)) + value
            fh.seek(where + _RECORD_HEADER)
            fh.write(body)
            changed = True
    return changed


"""``python -m formation.layout``: the layout of every message type as JSON, for a Rust test to
compare with ``size_of``, ``align_of`` and ``offset_of!``.

The output is one object keyed by the Rust type's name (``"Sensing"``, ``"WheelCommand"``, ...);
each value holds ``type_name`` (the iceoryx2 type name), ``size`` and ``align`` in bytes, and
``fields``: an object keyed by the Rust field name, in declaration order, each with ``offset``
and ``size`` in bytes.
"""

import ctypes
import json
import sys

from .messages import TYPES


def layout() -> dict:
    """The layout of every type in ``messages.TYPES``."""
    out = {}
    for name, cls in TYPES.items():
        fields = {}
        for field, ctype in cls._fields_:
            descriptor = getattr(cls, field)
            fields[field] = {"offset": descriptor.offset, "size": ctypes.sizeof(ctype)}
        out[name] = {
            "type_name": cls.type_name(),
            "size": ctypes.sizeof(cls),
            "align": ctypes.alignment(cls),
            "fields": fields,
        }
    return out


def main() -> int:
    json.dump(layout(), sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

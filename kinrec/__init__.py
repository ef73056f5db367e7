"""kinrec — learn household objects from RGB-D views, then find and name them on a table.

Data flows through the sub-packages in this order::

    io  ->  segment  ->  features  ->  db  ->  recognize  ->  evaluate
                                                   cli (thin: parse, call, print)
"""

from typing import Any

from kinrec.errors import DatabaseError, InputError, KinrecError

__version__ = "0.1.0"
__all__ = ["DatabaseError", "Frame", "InputError", "Intrinsics", "KinrecError", "__version__"]


def __getattr__(name: str) -> Any:
    # Frame and Intrinsics load numpy: imported on first use so `kinrec --help` starts without it.
    if name in ("Frame", "Intrinsics"):
        from kinrec import frame

        return getattr(frame, name)
    raise AttributeError(f"module 'kinrec' has no attribute {name!r}")

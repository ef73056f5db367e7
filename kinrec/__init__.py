"""kinrec — learn household objects from RGB-D views, then find and name them on a table.

Data flows through the sub-packages in this order::

    io  ->  segment  ->  features  ->  db  ->  recognize  ->  evaluate
                                                   cli (thin: parse, call, print)
"""

from kinrec.errors import DatabaseError, InputError, KinrecError
from kinrec.frame import Frame, Intrinsics

__version__ = "0.1.0"
__all__ = ["DatabaseError", "Frame", "InputError", "Intrinsics", "KinrecError", "__version__"]

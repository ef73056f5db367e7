"""Model database: training views in memory (``ViewRecord``, ``ModelViews``) and on disk (``ModelDB``)."""

from kinrec.db.store import FORMAT, SCHEMA_VERSION, ModelDB
from kinrec.db.views import DESCRIPTOR_SIZES, ModelViews, ViewRecord

__all__ = ["DESCRIPTOR_SIZES", "FORMAT", "SCHEMA_VERSION", "ModelDB", "ModelViews", "ViewRecord"]

"""Recognition pipelines: one module per pipeline (``vfh.py``, ``fpfh_hue.py``), each registered in
``registry`` under its ``--method`` name; one ``Detection`` type for all.

    make_recognizer(method, models) -> Recognizer        (method: one of method_names())
    Recognizer.recognize(frame) -> RecognitionResult   (segment, describe, name)
    describe_view(frame, name=...) -> ViewRecord       (a database row, for training)
"""

from __future__ import annotations

from kinrec.recognize import fpfh_hue as _fpfh_hue_module  # noqa: F401  (registers "fpfh-hue")
from kinrec.recognize import vfh as _vfh_module  # noqa: F401  (registers "vfh", the default)
from kinrec.recognize.config import DescribeConfig, FpfhHueConfig, VerificationConfig, VfhConfig
from kinrec.recognize.description import (
    DescriptorInput,
    ObjectDescription,
    describe_points,
    describe_view,
    descriptor_keys,
    register_descriptor,
)
from kinrec.recognize.detection import UNKNOWN, Detection, Hypothesis
from kinrec.recognize.fpfh_hue import FpfhHuePipeline
from kinrec.recognize.recognizer import RecognitionResult, Recognizer, make_recognizer
from kinrec.recognize.registry import (
    DEFAULT_METHOD,
    Method,
    MethodConfigs,
    Pipeline,
    SceneContext,
    get_method,
    load_method_configs,
    method_names,
    register,
    unregister,
)
from kinrec.recognize.vfh import VfhPipeline

__all__ = ["DEFAULT_METHOD", "UNKNOWN", "DescribeConfig", "DescriptorInput", "Detection", "FpfhHueConfig",
           "FpfhHuePipeline", "Hypothesis", "Method", "MethodConfigs", "ObjectDescription", "Pipeline",
           "RecognitionResult", "Recognizer", "SceneContext", "VerificationConfig", "VfhConfig", "VfhPipeline",
           "describe_points", "describe_view", "descriptor_keys", "get_method", "load_method_configs",
           "make_recognizer", "method_names", "register", "register_descriptor", "unregister"]

# The 2D / 2.5D pipelines register after the 3D ones, so --method lists vfh, fpfh-hue first.
from kinrec.recognize import color_hist as _color_hist_module  # noqa: E402, F401  (registers "color-hist")
from kinrec.recognize import fused as _fused_module  # noqa: E402, F401  (registers "fused")
from kinrec.recognize import hough as _hough_module  # noqa: E402, F401  (registers "hough")
from kinrec.recognize import keypoints as _keypoints_module  # noqa: E402, F401  (registers "sift", "orb")

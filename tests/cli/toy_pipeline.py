"""A toy recognition method, the worked example of docs/adding-a-method.md: one module, one
``register(Method(...))`` line. It names each object after the training view whose height is
nearest, ``unknown`` when no view is within ``max_height_difference``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinrec.db import ModelViews
from kinrec.recognize import UNKNOWN, DescribeConfig, Detection, Method, ObjectDescription, SceneContext, register


@dataclass(frozen=True)
class ToyConfig:
    """The toy's one setting."""

    max_height_difference: float = 0.05
    """Metres: an object whose height is farther than this from every view's is unknown."""


class ToyPipeline:
    """Names each object after the training view of the nearest height."""

    def __init__(self, models: ModelViews, config: ToyConfig, describe: DescribeConfig) -> None:
        self.models = models
        self.config = config
        self.heights = models.sizes[:, 2]  # (V,) each view's height above its table (m)

    def recognize(self, objects: list[ObjectDescription], scene: SceneContext) -> list[Detection]:
        detections = []
        for i, obj in enumerate(objects):
            gap = np.abs(self.heights - obj.size[2])
            view = int(np.argmin(gap))
            near = gap[view] <= self.config.max_height_difference
            detections.append(Detection(
                index=i, name=str(self.models.names[view]) if near else UNKNOWN, distance=float(gap[view]),
                confidence=float(1 - gap[view] / (gap[view] + self.config.max_height_difference)),
                centroid=obj.centroid, size=obj.size))
        return detections


TOY = Method(name="toy", pipeline=ToyPipeline, config=ToyConfig, table="toy", descriptors=(), calibrate=None,
             summary="names each object after the training view of the nearest height (an example)")


def install() -> None:
    register(TOY)

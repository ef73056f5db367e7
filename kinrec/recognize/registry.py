"""The pipeline registry: every ``--method`` name, its pipeline class, config, TOML table and needs.

A pipeline is one module that ends with one ``register(Method(...))`` line (see
``docs/adding-a-method.md``); ``kinrec recognize``, ``evaluate``, ``train`` and the benches take
their method choices, config loading, database descriptor keys and training-time calibration from
here, so nothing else lists method names::

    method = get_method("vfh")
    config = method.load_config(Path("my.toml"), {"k": 7})   # the [vfh] table, then overrides
    pipeline = method.pipeline(models, config, DescribeConfig())
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from kinrec.config import ConfigFile
from kinrec.db.views import ModelViews
from kinrec.errors import InputError
from kinrec.frame import Frame
from kinrec.recognize.config import DescribeConfig
from kinrec.recognize.description import ObjectDescription
from kinrec.recognize.detection import Detection
from kinrec.recognize.verification import SceneDepth
from kinrec.segment.config import SegmentConfig

__all__ = ["DEFAULT_METHOD", "Calibration", "Method", "MethodConfigs", "Pipeline", "SceneContext",
           "TRAINED_METHODS", "calibrate_all", "get_method", "load_method_configs", "method_descriptors",
           "method_names", "methods", "parse_methods", "register", "unregister"]

Calibration = dict[str, Any]
"""Figures stored in the database's ``/stats`` (floats, or nested JSON-able per-object figures)."""


@dataclass(frozen=True)
class SceneContext:
    """What a pipeline may look at besides the described objects."""

    frame: Frame
    """The whole frame (points, colours, shape, intrinsics): 2D pipelines crop it."""
    depth: SceneDepth | None
    """Organised depth for occlusion-aware verification (None for unorganised frames)."""


class Pipeline(Protocol):
    """One recogniser. Built once per model set; names the described objects of one frame."""

    def __init__(self, models: ModelViews, config: Any, describe: DescribeConfig) -> None: ...

    def recognize(self, objects: list[ObjectDescription], scene: SceneContext) -> list[Detection]:
        """One ``Detection`` per object, in order (``index`` = position in ``objects``)."""
        ...


@dataclass(frozen=True)
class Method:
    """One registered recognition method."""

    name: str
    """The ``--method`` value: ``vfh``, ``fpfh-hue``, ..."""
    pipeline: type
    """The class implementing ``Pipeline``."""
    config: type
    """Its frozen config dataclass (the papers' defaults)."""
    table: str
    """Its TOML table: ``vfh``, ``fpfh_hue``, ..."""
    descriptors: tuple[str, ...]
    """Database descriptor keys it needs (``vfh``, ``crh``, ...)."""
    calibrate: Callable[[ModelViews], Calibration] | None
    """Thresholds computed from the database at training time and stored in its ``/stats``."""
    summary: str
    """One line for ``--help`` and ``kinrec evaluate`` reports."""
    uses_every_descriptor: bool = False
    """A query object gets every descriptor the database holds, not only ``descriptors`` (a method
    that combines whatever evidence there is, such as ``fused``)."""
    config_descriptors: Callable[[Any], tuple[str, ...]] | None = None
    """Database keys that options of a config (an instance of ``config``) add to ``descriptors``:
    color-hist's ``keypoints = "orb"`` also reads the views' ORB keypoints."""

    def needs(self, config: Any | None = None) -> tuple[str, ...]:
        """The database keys this method reads under ``config`` (None: the defaults'
        ``descriptors``), so that ``train``, ``recognize`` and ``evaluate`` store and load them."""
        extra = self.config_descriptors(config) if config is not None and self.config_descriptors else ()
        return tuple(dict.fromkeys((*self.descriptors, *extra)))

    def query_descriptors(self, models: ModelViews) -> tuple[str, ...]:
        """The descriptor keys to compute for a query object against ``models``."""
        if self.uses_every_descriptor:
            return tuple(dict.fromkeys((*self.descriptors, *models.descriptors)))
        return self.descriptors

    def load_config(self, path: Path | ConfigFile | None = None, overrides: dict[str, Any] | None = None) -> Any:
        """The method's config: defaults, then the TOML file's ``[table]`` (``path``: a file, or one
        already read by ``read_config``), then ``overrides``."""
        from kinrec.config import load_config

        return load_config(self.config, path, self.table, overrides)

    def check_models(self, models: ModelViews, source: str | Path | None = None) -> None:
        """InputError when ``models`` lacks a descriptor this method needs, or - for a method
        calibrated at training - was trained (``kinrec train --methods``) without this method."""
        missing = [k for k in self.descriptors if k not in models.descriptors]
        trained = models.stats.get(TRAINED_METHODS)
        if missing:
            raise InputError(f"the database has no {', '.join(missing)} descriptors, which --method "
                             f"{self.name} needs; re-train it with {_retrain_hint(trained, self.name)}", source)
        if self.calibrate is not None and isinstance(trained, list) and self.name not in trained:
            raise InputError(f"the database was trained for --methods {','.join(trained)}, without the "
                             f"calibration of --method {self.name}; re-train it with "
                             f"{_retrain_hint(trained, self.name)}", source)


TRAINED_METHODS = "trained_methods"
"""``/stats`` key: the methods ``kinrec train --methods`` described and calibrated the database for
(absent in databases trained for every method before the option existed)."""


def _retrain_hint(trained: object, name: str) -> str:
    """``kinrec train --methods ...`` adding ``name`` to the methods a database was trained for."""
    names = [str(n) for n in trained] if isinstance(trained, list) else []
    return f"`kinrec train --methods {','.join(dict.fromkeys([*names, name]))}`"


_METHODS: dict[str, Method] = {}

DEFAULT_METHOD = "vfh"
"""The ``--method`` used when none is given (the papers' main pipeline)."""


def register(method: Method) -> None:
    """Make ``method`` available as ``--method NAME`` (a later registration of a name replaces it)."""
    _METHODS[method.name] = method


def unregister(name: str) -> None:
    """Remove a registered method (tests that register a toy pipeline clean up with this)."""
    _METHODS.pop(name, None)


def method_names() -> tuple[str, ...]:
    """The registered ``--method`` names: the default first, then in registration order."""
    return tuple(sorted(_METHODS, key=lambda n: n != DEFAULT_METHOD))


def methods() -> tuple[Method, ...]:
    """The registered methods, in ``method_names()`` order."""
    return tuple(_METHODS[n] for n in method_names())


def get_method(name: str) -> Method:
    """The method registered as ``name``; InputError listing the registered names otherwise."""
    try:
        return _METHODS[name]
    except KeyError:
        raise InputError(f"unknown method {name!r}; choose one of {', '.join(method_names())}") from None


def parse_methods(text: str | Iterable[str] | None) -> tuple[str, ...] | None:
    """Method names from ``--methods vfh,fpfh-hue`` (comma-separated, or already a list), each
    checked against the registry, in the registry's order; None (or "" / "all") for every method.

    Raises:
        InputError: an unknown name (listing the registered ones).
    """
    if text is None:
        return None
    parts = text.split(",") if isinstance(text, str) else list(text)
    names = [p.strip() for p in parts if p.strip()]
    if not names or names == ["all"]:
        return None
    for n in names:
        get_method(n)
    return tuple(n for n in method_names() if n in names)


def method_descriptors(names: Iterable[str] | None = None,
                       configs: Mapping[str, Any] | None = None) -> tuple[str, ...] | None:
    """The database descriptor keys methods ``names`` need (``Method.needs`` under ``configs[name]``
    when given, else ``Method.descriptors``; in first-use order); None for every method (``names``
    None: every registered descriptor)."""
    if names is None:
        return None
    configs = configs or {}
    return tuple(dict.fromkeys(k for n in names for k in get_method(n).needs(configs.get(n))))


def calibrate_all(models: ModelViews, names: Iterable[str] | None = None) -> Calibration:
    """Every registered method's calibration of ``models`` (methods whose descriptors the models
    lack are skipped), merged into one ``/stats`` dict. ``names``: only these methods (an evaluation
    fold scores one method, and needs only its thresholds)."""
    stats: Calibration = {}
    wanted = None if names is None else set(names)
    for m in methods():
        if wanted is not None and m.name not in wanted:
            continue
        if m.calibrate is not None and all(k in models.descriptors for k in m.descriptors):
            stats.update(m.calibrate(models))
    return stats


@dataclass(frozen=True)
class MethodConfigs:
    """Everything a command needs to build a method's recogniser, loaded one way for all commands."""

    method: Method
    pipeline: Any
    """An instance of ``method.config``."""
    describe: DescribeConfig
    segment: SegmentConfig | None
    """None: the segmenter's defaults (no ``--config`` file)."""


def load_method_configs(name: str, path: Path | ConfigFile | None = None, stats: dict[str, Any] | None = None,
                        overrides: dict[str, Any] | None = None) -> MethodConfigs:
    """The configs of method ``name``: its TOML table (``Method.table``) then ``overrides``, the
    ``[describe]`` table with the database's own VFH binning (``stats["describe_binning"]``, so
    queries are described as the database was), and the ``[segment]`` table when ``path`` is given.
    """
    from kinrec.config import load_config, read_config

    method = get_method(name)
    file = read_config(path) if path is not None else None  # once: a pipe cannot be read twice
    binning = (stats or {}).get("describe_binning")
    describe = load_config(DescribeConfig, file, "describe", {"binning": binning} if binning else None)
    segment = load_config(SegmentConfig, file, "segment") if file is not None else None
    return MethodConfigs(method, method.load_config(file, overrides), describe, segment)

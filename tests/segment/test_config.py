"""``SegmentConfig``: frozen, every field documented, overridable from TOML."""

from __future__ import annotations

import ast
import dataclasses
import inspect

import pytest

from kinrec.config import load_config
from kinrec.errors import InputError
from kinrec.segment import SegmentConfig


def test_every_field_has_a_docstring():
    body = ast.parse(inspect.getsource(SegmentConfig)).body[0].body
    fields = [f.name for f in dataclasses.fields(SegmentConfig)]
    documented = [node.target.id for node, nxt in zip(body, body[1:])
                  if isinstance(node, ast.AnnAssign) and isinstance(nxt, ast.Expr)
                  and isinstance(nxt.value, ast.Constant) and len(nxt.value.value.strip()) > 20]
    assert documented == fields


def test_frozen_and_defaults():
    cfg = SegmentConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.z_max = 2.0  # type: ignore[misc]
    assert (cfg.voxel_leaf, cfg.plane_distance, cfg.cluster_tolerance) == (0.005, 0.01, 0.02)
    assert (cfg.height_min, cfg.height_max) == (0.01, 0.5)
    assert (cfg.table_normal_angle, cfg.object_min_height) == (10, 0.06)


def test_toml_overrides(tmp_path):
    path = tmp_path / "seg.toml"
    path.write_text("[segment]\ncrease_angle = 30\ntable_normal = [0, -1, 0]\n")
    cfg = load_config(SegmentConfig, path, section="segment", overrides={"z-max": "1.2"})
    assert cfg.crease_angle == 30.0 and cfg.table_normal == (0.0, -1.0, 0.0) and cfg.z_max == 1.2
    path.write_text("[segment]\ncrease_angel = 30\n")
    with pytest.raises(InputError, match="crease_angel"):
        load_config(SegmentConfig, path, section="segment")

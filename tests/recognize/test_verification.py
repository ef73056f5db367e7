"""Global hypothesis verification keeps hypotheses that explain the scene and drops the others."""

from __future__ import annotations

import numpy as np

from kinrec.recognize.verification import PosedHypothesis, verify


def _box(n: int, size: tuple[float, float, float], rng: np.random.Generator) -> np.ndarray:
    return (rng.random((n, 3)) * np.array(size)).astype(np.float32)


def test_true_hypothesis_kept_and_wrong_dropped() -> None:
    rng = np.random.default_rng(1)
    model = _box(600, (0.1, 0.1, 0.02), rng)
    shift = np.eye(4)
    shift[:3, 3] = [0.0, 0.0, 1.0]
    scene = (model + np.array([0, 0, 1.0], np.float32)).astype(np.float32)
    wrong_pose = np.eye(4)
    wrong_pose[:3, 3] = [0.3, 0.0, 1.0]  # places the model where there is nothing
    hyps = [PosedHypothesis(model, None, shift), PosedHypothesis(model, None, wrong_pose)]
    keep = verify(hyps, scene)
    assert keep.tolist() == [True, False]


def test_duplicate_explanations_keep_one() -> None:
    rng = np.random.default_rng(2)
    model = _box(500, (0.08, 0.08, 0.02), rng)
    pose = np.eye(4)
    hyps = [PosedHypothesis(model, None, pose), PosedHypothesis(model.copy(), None, pose)]
    keep = verify(hyps, model)
    assert keep.sum() == 1


def test_empty() -> None:
    assert verify([], np.zeros((0, 3), np.float32)).shape == (0,)

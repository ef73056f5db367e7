"""Steadier names on a live stream: a vote per object over the last N frames.

Each frame's recognition gives, per object, a track key (its centroid, metres), a name (None =
unknown) and a confidence. ``MultiFrameVote`` associates objects across frames by nearest centroid
(one-to-one, within ``radius``; SciPy's ``linear_sum_assignment`` on the gated distances) and names
each object by the most frequent name among its last ``window`` observations (ties: the larger summed
confidence, then the most recent). A track not seen for ``window`` frames is forgotten.

With ``probabilistic=True`` the observations carry each frame's probabilities (name -> P, None =
unknown; ``detection_probabilities``: the ``fused`` pipeline's calibrated ones) and the vote is the
name of highest mean log-probability over the window (the product of the frames' probabilities,
as the grasping paper's 9-frame vote combines independent looks; ``mean_log_probability``).

    vote = MultiFrameVote(window=5)
    for frame in source.frames():
        voted = vote_detections(vote, detections)      # or vote.update([(centroid, name, conf), ...])
"""

from __future__ import annotations

from collections import Counter, deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import linear_sum_assignment

from kinrec.recognize.detection import UNKNOWN, Detection

Observation = tuple  # (centroid (3,), name or None, confidence[, {name or None: probability}])

PROBABILITY_FLOOR = 1e-3
"""The least probability a name gets in a frame: one frame that missed the object (a bad segment)
cannot veto a name every other frame gave (log 0 would)."""


def detection_probabilities(det: Detection) -> dict[str | None, float]:
    """One frame's probability of each name for a detection: the hypotheses' ``score`` when they
    are probabilities (summing to at most 1, as ``fused`` gives) with the rest for unknown (None);
    else the detection's own name at its confidence and the rest unknown."""
    scores = [h.score for h in det.hypotheses]
    if scores and all(s is not None and 0.0 <= s <= 1.0 for s in scores) and sum(scores) <= 1.0 + 1e-6:
        probs: dict[str | None, float] = {}
        for h in det.hypotheses:
            probs[h.name] = probs.get(h.name, 0.0) + float(h.score)
    else:
        probs = {det.name: float(np.clip(det.confidence, 0.0, 1.0))} if det.known else {}
    probs[None] = max(0.0, 1.0 - sum(probs.values()))
    return probs


def mean_log_probability(distributions: Sequence[dict[str | None, float]], floor: float = PROBABILITY_FLOOR
                         ) -> dict[str | None, float]:
    """Normalised exp(mean over frames of log P(name)) for every name any frame gave.

    distributions: per frame, name (None = unknown) -> probability. Returns name -> probability
    (summing to 1). A name a frame did not list ranks below every name it listed and is one of the
    things its unknown mass covers ("none of my candidates"), so it gets the smaller of the frame's
    least listed probability and its P(unknown), at least ``floor``; a frame that listed nothing is
    neutral. (Giving an unlisted name only ``floor``, as before, let ``unknown``, present in every
    frame, outvote the right name whenever one frame's candidate list missed it.)
    """
    names = list(dict.fromkeys(n for d in distributions for n in d))
    if not names:
        return {}
    logp = np.zeros(len(names))
    for d in distributions:
        listed = [p for n, p in d.items() if n is not None]
        unlisted = min(d.get(None, 0.0), min(listed)) if listed else d.get(None, 1.0)
        logp += np.log([max(d.get(n, unlisted), floor) for n in names])
    logp /= len(distributions)
    w = np.exp(logp - logp.max())
    w /= w.sum()
    return dict(zip(names, w.tolist()))


@dataclass(frozen=True)
class VotedObject:
    """One object of the current frame with its voted name.

    Attributes:
        track_id: stable id of the object across frames.
        centroid: (3,) float64, this frame's centroid.
        name: the majority name over the track's last ``window`` observations (None = unknown).
        votes: how many of those observations gave ``name``; ``seen``: how many there are.
        confidence: mean confidence of the observations that gave ``name``.
        frame_name, frame_confidence: what this frame alone said.
    """

    track_id: int
    centroid: np.ndarray
    name: str | None
    votes: int
    seen: int
    confidence: float
    frame_name: str | None
    frame_confidence: float

    @property
    def share(self) -> float:
        return self.votes / self.seen if self.seen else 0.0


@dataclass
class _Track:
    track_id: int
    centroid: np.ndarray
    last_frame: int
    history: deque[tuple[int, str | None, float, dict | None]] = field(default_factory=deque)
    # (frame, name, conf, probabilities or None)


class MultiFrameVote:
    """Majority name per object over the last ``window`` frames (see the module docstring).

    Args:
        window: frames a vote spans (>= 1; 1 = no smoothing).
        radius: metres within which an object is taken to be the same as one of the previous frames
            (5 cm: a tabletop object barely moves, neighbours are farther apart).
        probabilistic: vote by mean log-probability (observations with probabilities) instead of
            by majority.
    """

    def __init__(self, window: int = 5, radius: float = 0.05, probabilistic: bool = False) -> None:
        if window < 1:
            raise ValueError("window must be >= 1")
        if not radius > 0:
            raise ValueError("radius must be positive")
        self.window = int(window)
        self.radius = float(radius)
        self.probabilistic = bool(probabilistic)
        self.frame = -1
        self._tracks: list[_Track] = []
        self._next_id = 0

    @property
    def tracks(self) -> int:
        return len(self._tracks)

    def reset(self) -> None:
        self.frame = -1
        self._tracks.clear()
        self._next_id = 0

    def update(self, observations: Iterable[Observation]) -> list[VotedObject]:
        """Add one frame's objects; returns them (in the given order) with their voted names."""
        self.frame += 1
        obs = [(np.asarray(o[0], dtype=np.float64).reshape(3), o[1], float(o[2]), o[3] if len(o) > 3 else None)
               for o in observations]
        # Forget tracks whose last observation left the window.
        self._tracks = [t for t in self._tracks if self.frame - t.last_frame < self.window]
        assigned: dict[int, _Track] = {}
        if obs and self._tracks:
            cur = np.stack([o[0] for o in obs])
            prev = np.stack([t.centroid for t in self._tracks])
            dist = np.linalg.norm(cur[:, None, :] - prev[None, :, :], axis=2)
            big = self.radius * 1e3 + 1.0
            rows, cols = linear_sum_assignment(np.where(dist <= self.radius, dist, big))
            for r, c in zip(rows, cols):
                if dist[r, c] <= self.radius:
                    assigned[int(r)] = self._tracks[int(c)]
        out: list[VotedObject] = []
        for i, (centroid, name, conf, probs) in enumerate(obs):
            track = assigned.get(i)
            if track is None:
                track = _Track(self._next_id, centroid, self.frame)
                self._next_id += 1
                self._tracks.append(track)
            track.centroid = centroid
            track.last_frame = self.frame
            track.history.append((self.frame, name, conf, probs))
            while track.history and self.frame - track.history[0][0] >= self.window:
                track.history.popleft()
            out.append(self._voted(track, centroid, name, conf))
        return out

    def _voted(self, track: _Track, centroid: np.ndarray, name: str | None, conf: float) -> VotedObject:
        counts = Counter(n for _, n, _, _ in track.history)
        if self.probabilistic:
            dists = [p if p is not None else ({n: c, None: 1.0 - c} if n is not None else {None: 1.0})
                     for _, n, c, p in track.history]
            fused = mean_log_probability(dists)
            best = max(fused, key=lambda n: (fused[n], n is not None))
            return VotedObject(track.track_id, centroid, best, counts.get(best, 0), len(track.history),
                               float(fused[best]), name, conf)
        conf_sum: dict[str | None, float] = {}
        last_seen: dict[str | None, int] = {}
        for f, n, c, _ in track.history:
            conf_sum[n] = conf_sum.get(n, 0.0) + c
            last_seen[n] = f
        best = max(counts, key=lambda n: (counts[n], conf_sum[n], last_seen[n]))
        return VotedObject(track.track_id, centroid, best, counts[best], len(track.history),
                           conf_sum[best] / counts[best], name, conf)


def vote_detections(voter: MultiFrameVote, detections: Sequence[Detection],
                    points: np.ndarray | None = None) -> list[VotedObject]:
    """Add one frame's detections to ``voter``: each is tracked by its centroid (from its point
    ``indices`` into ``points`` (N, 3) when it has none), unknown names vote None. Returns the voted
    objects, one per detection, in order."""
    obs: list[Observation] = []
    for d in detections:
        c = d.centroid
        if c is None and points is not None and d.indices is not None and len(d.indices):
            c = points[d.indices].astype(np.float64).mean(axis=0)
        obs.append((np.zeros(3) if c is None else c, d.name if d.known else None, d.confidence,
                    detection_probabilities(d) if voter.probabilistic else None))
    return voter.update(obs)


def renamed_by_vote(detections: Sequence[Detection], voted: Sequence[VotedObject]) -> list[Detection]:
    """Copies of ``detections`` named (and confident) as the vote says."""
    return [replace(d, name=v.name or UNKNOWN, confidence=v.confidence) for d, v in zip(detections, voted)]

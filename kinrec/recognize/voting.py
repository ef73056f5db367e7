"""Steadier names on a live stream: a majority vote per object over the last N frames.

Each frame's recognition gives, per object, a track key (its centroid, metres), a name (None =
unknown) and a confidence. ``MultiFrameVote`` associates objects across frames by nearest centroid
(one-to-one, within ``radius``; SciPy's ``linear_sum_assignment`` on the gated distances) and names
each object by the most frequent name among its last ``window`` observations (ties: the larger summed
confidence, then the most recent). A track not seen for ``window`` frames is forgotten.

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

Observation = tuple[Sequence[float] | np.ndarray, str | None, float]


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
    history: deque[tuple[int, str | None, float]] = field(default_factory=deque)  # (frame, name, conf)


class MultiFrameVote:
    """Majority name per object over the last ``window`` frames (see the module docstring).

    Args:
        window: frames a vote spans (>= 1; 1 = no smoothing).
        radius: metres within which an object is taken to be the same as one of the previous frames
            (5 cm: a tabletop object barely moves, neighbours are farther apart).
    """

    def __init__(self, window: int = 5, radius: float = 0.05) -> None:
        if window < 1:
            raise ValueError("window must be >= 1")
        if not radius > 0:
            raise ValueError("radius must be positive")
        self.window = int(window)
        self.radius = float(radius)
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
        obs = [(np.asarray(c, dtype=np.float64).reshape(3), name, float(conf))
               for c, name, conf in observations]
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
        for i, (centroid, name, conf) in enumerate(obs):
            track = assigned.get(i)
            if track is None:
                track = _Track(self._next_id, centroid, self.frame)
                self._next_id += 1
                self._tracks.append(track)
            track.centroid = centroid
            track.last_frame = self.frame
            track.history.append((self.frame, name, conf))
            while track.history and self.frame - track.history[0][0] >= self.window:
                track.history.popleft()
            out.append(self._voted(track, centroid, name, conf))
        return out

    def _voted(self, track: _Track, centroid: np.ndarray, name: str | None, conf: float) -> VotedObject:
        counts = Counter(n for _, n, _ in track.history)
        conf_sum: dict[str | None, float] = {}
        last_seen: dict[str | None, int] = {}
        for f, n, c in track.history:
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
        obs.append((np.zeros(3) if c is None else c, d.name if d.known else None, d.confidence))
    return voter.update(obs)


def renamed_by_vote(detections: Sequence[Detection], voted: Sequence[VotedObject]) -> list[Detection]:
    """Copies of ``detections`` named (and confident) as the vote says."""
    return [replace(d, name=v.name or UNKNOWN, confidence=v.confidence) for d, v in zip(detections, voted)]

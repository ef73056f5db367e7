"""MultiFrameVote: majority names per object across frames, association by nearest centroid."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.recognize.voting import MultiFrameVote

A = (0.0, 0.0, 1.0)
B = (0.30, 0.0, 1.0)


def test_majority_over_the_window_smooths_a_flicker():
    vote = MultiFrameVote(window=5)
    names = ["mug", "mug", "bowl", "mug", "bowl", "bowl", "bowl"]
    voted = [vote.update([(A, n, 0.8)])[0] for n in names]
    # Frame 2: 2 mug vs 1 bowl -> mug; frame 6 (last 5: bowl mug bowl bowl bowl) -> bowl.
    assert [v.name for v in voted] == ["mug", "mug", "mug", "mug", "mug", "bowl", "bowl"]
    assert voted[2].frame_name == "bowl"
    assert voted[-1].votes == 4 and voted[-1].seen == 5 and voted[-1].share == pytest.approx(0.8)
    assert len({v.track_id for v in voted}) == 1


def test_two_objects_keep_their_own_votes_when_their_order_changes():
    vote = MultiFrameVote(window=3)
    vote.update([(A, "mug", 0.9), (B, "box", 0.9)])
    vote.update([(B, "box", 0.9), (A, "mug", 0.9)])
    out = vote.update([(np.add(B, 0.01), "mug", 0.5), (np.add(A, -0.01), "box", 0.5)])
    assert [v.name for v in out] == ["box", "mug"]  # each object's majority, not the frame's label
    assert vote.tracks == 2


def test_objects_farther_than_the_radius_start_new_tracks():
    vote = MultiFrameVote(window=3, radius=0.05)
    first = vote.update([(A, "mug", 1.0)])[0]
    moved = vote.update([(np.add(A, (0.06, 0, 0)), "bowl", 1.0)])[0]
    assert moved.track_id != first.track_id and moved.name == "bowl"


def test_tracks_are_forgotten_after_the_window():
    vote = MultiFrameVote(window=2)
    first = vote.update([(A, "mug", 1.0)])[0]
    vote.update([])
    vote.update([])
    again = vote.update([(A, "bowl", 1.0)])[0]
    assert again.track_id != first.track_id and again.name == "bowl"
    assert vote.tracks == 1


def test_ties_go_to_the_larger_confidence_then_the_latest():
    vote = MultiFrameVote(window=4)
    vote.update([(A, "mug", 0.9)])
    out = vote.update([(A, "bowl", 0.4)])[0]
    assert out.name == "mug" and out.confidence == pytest.approx(0.9)
    vote2 = MultiFrameVote(window=4)
    vote2.update([(A, "mug", 0.5)])
    assert vote2.update([(A, "bowl", 0.5)])[0].name == "bowl"


def test_unknown_is_a_name_that_can_win():
    vote = MultiFrameVote(window=3)
    for name in (None, None, "mug"):
        out = vote.update([(A, name, 0.0 if name is None else 0.9)])[0]
    assert out.name is None and out.votes == 2


def test_bad_arguments():
    with pytest.raises(ValueError):
        MultiFrameVote(window=0)
    with pytest.raises(ValueError):
        MultiFrameVote(radius=0)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.sampled_from(["mug", "bowl", "box"]), min_size=1, max_size=12),
       st.integers(1, 6),
       st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(0.5, 2)))
def test_vote_is_the_window_majority_for_one_still_object(names, window, centroid):
    vote = MultiFrameVote(window=window)
    for i, name in enumerate(names):
        out = vote.update([(centroid, name, 1.0)])[0]
        recent = names[max(0, i - window + 1):i + 1]
        counts = {n: recent.count(n) for n in recent}
        assert out.votes == max(counts.values()) == counts[out.name]
        assert out.seen == len(recent)


@settings(max_examples=30, deadline=None)
@given(st.permutations(range(4)), st.floats(-0.02, 0.02))
def test_association_ignores_the_order_objects_come_in(order, jitter):
    spots = [np.array([0.2 * i, 0.0, 1.0]) for i in range(4)]
    labels = ["a", "b", "c", "d"]
    vote = MultiFrameVote(window=3)
    ids = {v.name: v.track_id for v in vote.update([(s, n, 1.0) for s, n in zip(spots, labels)])}
    out = vote.update([(spots[i] + jitter, labels[i], 1.0) for i in order])
    assert [v.track_id for v in out] == [ids[labels[i]] for i in order]


def test_a_name_one_frame_did_not_list_is_not_outvoted_by_unknown():
    """Eight frames say "mug" at 0.6; one frame's short candidate list missed it (its unknown mass
    0.5). The unlisted name takes that frame's P(unknown) (its least listed name is likelier), so
    the vote stays "mug"; a name listed low ranks no higher than one left out."""
    from kinrec.recognize.voting import mean_log_probability

    frames = [{"mug": 0.6, "bowl": 0.1, None: 0.3}] * 8 + [{"box": 0.5, None: 0.5}]
    fused = mean_log_probability(frames)
    assert max(fused, key=fused.get) == "mug"
    assert fused["mug"] > fused[None] > fused["box"]
    # "bowl" left out of the second frame takes min(0.5 listed, 0.5 unknown): a geometric mean
    low = mean_log_probability([{"mug": 0.5, "bowl": 0.05, None: 0.45}, {"mug": 0.5, None: 0.5}])
    g_bowl, g_unknown = np.sqrt(0.05 * 0.5), np.sqrt(0.45 * 0.5)
    assert low["bowl"] == pytest.approx(g_bowl / (0.5 + g_bowl + g_unknown))


def test_probability_vote_lifts_a_noisy_single_frame_decision():
    """Each frame names the right object with probability 0.55 as its top (else a random wrong
    name, the right one then second or absent): nine-frame votes are right more often."""
    from kinrec.recognize.voting import mean_log_probability

    rng = np.random.default_rng(0)
    names = ["mug", "bowl", "box", "can", "cup"]
    frames = []
    for _ in range(400):
        if rng.random() < 0.55:
            frames.append({"mug": 0.5, str(rng.choice(names[1:])): 0.2, None: 0.3})
        else:
            d = {str(rng.choice(names[1:])): 0.5, None: 0.3}
            if rng.random() < 0.5:
                d["mug"] = 0.15
            frames.append(d)
    single = np.mean([max(f, key=f.get) == "mug" for f in frames])
    voted = []
    for i in range(0, len(frames) - 9):
        fused = mean_log_probability(frames[i:i + 9])
        voted.append(max(fused, key=fused.get) == "mug")
    assert single < 0.6 and np.mean(voted) > single + 0.1

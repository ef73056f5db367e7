"""File names: which RGB-D pairs are recognised, what a frame's stem is, and output names that never collide.

The accepted pair names are data (``PAIR_PATTERNS``), read by the pair finder (``match_pair``), the
folder scanner and the "no scenes found" message, so the three always agree. Files that sit beside
frames but are not colour images (instance-label PNGs, object masks, kinrec's own ``--out`` images)
are recognised by ``is_auxiliary_image`` and never taken for a colour image.

Outputs: ``output_stems`` gives each input a stem of its own (two inputs with one stem from different
folders get their parent folders prefixed) and ``remove_stale_outputs`` clears a stem's outputs of an
earlier run before new ones are written, so a rerun that finds fewer objects leaves no old object.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from kinrec.errors import InputError

__all__ = ["AUX_FOLDERS", "FOLDER_PAIRS", "OUTPUT_PATTERN", "PAIR_PATTERNS", "PairPattern", "accepted_names",
           "frame_stem", "is_auxiliary_image", "is_depth_name", "is_pair_or_aux_folder", "match_pair",
           "no_scenes_error", "output_stems", "remove_stale_outputs"]


@dataclass(frozen=True)
class PairPattern:
    """Colour and depth file names of one frame in one folder; ``{stem}`` is the frame's name.

    A pattern without ``{stem}`` (``color.png`` + ``depth.png``) names the one frame of its folder,
    whose stem is then the folder's name.
    """

    color: str
    depth: str
    example: str

    def regex(self, which: str) -> re.Pattern[str]:
        template = self.color if which == "color" else self.depth
        return re.compile(re.escape(template).replace(re.escape("{stem}"), "(?P<stem>.+)") + r"\Z",
                          re.IGNORECASE)


# Order matters: the first pattern a name fits wins. Suffixed names come before the bare
# ``<stem>.png`` (which any PNG fits), and ``<stem>.color.png`` before ``<stem>.png``.
PAIR_PATTERNS: tuple[PairPattern, ...] = (
    PairPattern("{stem}_rgb.png", "{stem}_depth.png", "kinrec's write_rgbd"),
    PairPattern("{stem}-color.png", "{stem}-depth.png", "YCB-Video, SceneNN, 7-Scenes"),
    PairPattern("{stem}.color.png", "{stem}.depth.png", "Amazon Picking Challenge toolbox"),
    PairPattern("color.png", "depth.png", "one frame per folder, e.g. GraspNet-style captures"),
    PairPattern("{stem}.png", "{stem}_depth.png", "Washington RGB-D Scenes"),
)

# Sibling folders holding one frame's colour and depth under one file name (TUM, BOP, GraspNet).
# BOP keeps colour as .jpg in some datasets, so the colour file may be .png or .jpg.
FOLDER_PAIRS: tuple[tuple[str, str], ...] = (("rgb", "depth"), ("color", "depth"))
_COLOR_SUFFIXES = (".png", ".jpg", ".jpeg")

# Folders beside rgb/ + depth/ that hold masks or labels, never frames (BOP, YCB, kinrec --out).
AUX_FOLDERS = ("label", "labels", "mask", "masks", "mask_visib", "instance", "instances", "segmentation")

# Per-frame images that are not colour images: instance labels, masks, kinrec's own outputs.
_AUX_NAME = re.compile(r"\A(?:label|labels|mask|masks|instance)\.png\Z"
                       r"|[_.-](?:label|labels|mask|masks|instance|overlay)(?:[_.-][\w.-]*)?\.png\Z", re.IGNORECASE)

# What ``kinrec segment --out`` writes for a stem: ``<stem>_object<i>.pcd``, ``_labels.png``, ``_overlay.png``.
OUTPUT_PATTERN = r"_(?:object\d+\.pcd|labels\.png|overlay\.png)"


def accepted_names() -> list[str]:
    """Human-readable list of the frame names looked for (for messages and ``--help``)."""
    names = ["<name>.pcd"]
    names += [f"{p.color} + {p.depth}".replace("{stem}", "<stem>") for p in PAIR_PATTERNS]
    names += [f"{c}/<name>.png + {d}/<name>.png" for c, d in FOLDER_PAIRS]
    names.append("Washington crops <stem>_crop.png + _depthcrop.png + _maskcrop.png + _loc.txt")
    return names


def no_scenes_error(paths: Iterable[str | Path]) -> InputError:
    """The ``InputError`` for inputs that hold no frame, listing every accepted name."""
    where = ", ".join(str(p) for p in paths) or "(no input)"
    return InputError(f"no scenes found; looked for {'; '.join(accepted_names())}", where)


def is_pair_or_aux_folder(folder: str | Path) -> bool:
    """True for a subfolder that belongs to its parent's frames rather than holding frames of its own:
    the ``rgb/`` or ``depth/`` of a folder pair, or a label/mask folder (``AUX_FOLDERS``)."""
    folder = Path(folder)
    if folder.name.lower() in AUX_FOLDERS:
        return True
    return any(folder.name in pair and all((folder.parent / f).is_dir() for f in pair) for pair in FOLDER_PAIRS)


def is_auxiliary_image(path: str | Path) -> bool:
    """True for PNGs beside frames that are not colour images (``*-label.png``, ``*_mask*.png``,
    ``label.png``, kinrec's ``*_labels.png`` / ``*_overlay.png``) and for files in ``AUX_FOLDERS``."""
    path = Path(path)
    if path.parent.name.lower() in AUX_FOLDERS:
        return True
    return _AUX_NAME.search(path.name) is not None


def _folder_pair(path: Path) -> tuple[Path, Path, str] | None:
    """(colour, depth, stem) for a file in ``rgb/`` or ``depth/`` whose sibling folder exists."""
    parent, top = path.parent, path.parent.parent
    for color_dir, depth_dir in FOLDER_PAIRS:
        if parent.name == depth_dir and (top / color_dir).is_dir():
            color = next((top / color_dir / (path.stem + s) for s in _COLOR_SUFFIXES
                          if (top / color_dir / (path.stem + s)).is_file()), top / color_dir / path.name)
            return color, path, path.stem
        if parent.name == color_dir and (top / depth_dir).is_dir():
            return path, top / depth_dir / (path.stem + ".png"), path.stem
    return None


def is_depth_name(path: str | Path) -> bool:
    """True for the depth half of a pair by its name (any ``PAIR_PATTERNS`` depth, or ``depth/*.png``)."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        return False
    if path.parent.name == "depth" and any((path.parent.parent / c).is_dir() for c, _ in FOLDER_PAIRS):
        return True
    return any(p.regex("depth").match(path.name) for p in PAIR_PATTERNS)


def match_pair(path: str | Path) -> tuple[Path, Path, str]:
    """(colour, depth, stem) of the pair ``path`` (either file) belongs to, by ``PAIR_PATTERNS``.

    The partner may not exist: the caller checks. For a depth name several colour names may fit
    (``x_depth.png`` is the partner of ``x_rgb.png`` and of ``x.png``): the first that exists wins.
    """
    path = Path(path)
    folder = _folder_pair(path)
    if folder is not None:
        return folder
    d, name = path.parent, path.name
    for which in ("depth", "color"):
        candidates = []
        for pattern in PAIR_PATTERNS:
            m = pattern.regex(which).match(name)
            if m is None:
                continue
            stem = m.groupdict().get("stem") or d.resolve().name
            color = d / pattern.color.format(stem=stem) if "{stem}" in pattern.color else d / pattern.color
            depth = d / pattern.depth.format(stem=stem) if "{stem}" in pattern.depth else d / pattern.depth
            candidates.append((color, depth, stem))
            if which == "color":
                return candidates[0]  # colour names fit one pattern only (ordered most specific first)
        if candidates:
            partner = 0 if which == "depth" else 1
            return next((c for c in candidates if c[partner].is_file()), candidates[0])
    raise InputError("not a colour or depth image of an RGB-D pair (expected one of: "
                     f"{'; '.join(accepted_names()[1:-1])})", path)


def frame_stem(path: str | Path) -> str:
    """The name of the frame a file belongs to: a pair's ``{stem}`` (``000002`` for
    ``000002-color.png``, the folder's name for ``color.png``), a Washington view's stem, or the
    file's stem (``learn3`` for ``learn3.pcd``)."""
    path = Path(path)
    if path.suffix.lower() == ".png" and not is_auxiliary_image(path):
        from kinrec.io.washington import washington_stem

        stem = washington_stem(path)
        if stem is not None:
            return stem
        try:
            return match_pair(path)[2]
        except InputError:
            pass
    return path.stem


def output_stems(paths: Sequence[str | Path], *, by_frame: bool = False) -> list[tuple[str, bool]]:
    """A distinct output stem per input, in order: (stem, prefixed).

    The stem is the file's (``scene_rgb`` for ``scene_rgb.png``, what ``segment --out`` has always
    used), or with ``by_frame`` the frame's (``frame_stem``: ``scene``). Inputs whose stems are
    equal get their parent folders' names prefixed,
    one more folder at a time until the stems differ (``a/000002-color.png`` and
    ``b/000002-color.png`` -> ``a_000002`` and ``b_000002``); ``prefixed`` says it was done, so the
    caller can say so. One file given twice keeps its stem the first time and ``_2`` after.
    """
    paths = [Path(p) for p in paths]
    base = [frame_stem(p) if by_frame else p.stem for p in paths]
    stems = list(base)
    groups: dict[str, list[int]] = {}
    for i, s in enumerate(base):
        groups.setdefault(s, []).append(i)
    for members in groups.values():
        distinct = {paths[i].resolve() for i in members}
        if len(distinct) < 2:
            continue  # one file given twice: numbered below
        for depth in range(1, 9):
            prefixed = {i: _prefixed(paths[i], base[i], depth) for i in members}
            stems_of = {}
            for i in members:
                stems_of.setdefault(prefixed[i], set()).add(paths[i].resolve())
            if all(len(v) == 1 for v in stems_of.values()):
                break
        for i in members:
            stems[i] = prefixed[i]
    seen: dict[str, int] = {}
    out = []
    for s, b in zip(stems, base):
        seen[s] = seen.get(s, 0) + 1
        unique = s if seen[s] == 1 else f"{s}_{seen[s]}"
        out.append((unique, unique != b))
    return out


def _prefixed(path: Path, stem: str, depth: int) -> str:
    """``stem`` with the names of ``depth`` parent folders before it (``rgb/``-like ones left out)."""
    parents = [q.name for q in path.resolve().parents][:depth]
    # Folders named rgb/ or depth/ say nothing about which scene a frame is.
    parents = [q for q in parents if q and q.lower() not in ("rgb", "color", "depth")] or parents
    return "_".join([*reversed(parents), stem])


def remove_stale_outputs(out_dir: str | Path, stem: str) -> list[Path]:
    """Delete ``<stem>_object<i>.pcd``, ``<stem>_labels.png`` and ``<stem>_overlay.png`` in ``out_dir``
    (an earlier run's outputs for this stem; other stems' files are kept). Returns what was removed.

    Raises ``InputError`` naming the file when one cannot be removed.
    """
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        return []
    own = re.compile(re.escape(stem) + OUTPUT_PATTERN + r"\Z")
    removed = []
    for path in sorted(out_dir.iterdir()):
        if own.match(path.name) and path.is_file():
            try:
                path.unlink()
            except OSError as exc:
                raise InputError(f"cannot remove an earlier run's output ({exc.strerror or exc}); "
                                 "remove it or choose another --out", path) from None
            removed.append(path)
    return removed

"""Segment scenes into tables and the objects standing on them.

SCENE is a PCD file, an RGB-D PNG pair or a folder of them. Methods: auto (kinrec's region growing on
organised frames; the dominant plane otherwise), plane (PCL's dominant-plane pipeline) and tables (the
RoboCup thesis' multi-table detector). Parameters come from SegmentConfig, overridable with --config
FILE.toml (its "segment" table, or top-level keys) and the options below.

With --out DIR: <stem>_object<i>.pcd per object, <stem>_labels.png (16-bit, 0 background, i + 1 =
object i) and <stem>_overlay.png (objects outlined and numbered), <stem> being the frame's stem (000004
for 000004-color.png + 000004-depth.png); an earlier run's <stem>_* outputs are replaced, and inputs of
one stem from different folders get the folder prefixed. With --json: one line
per scene ("scene" is the input path).
"""

from __future__ import annotations

from pathlib import Path

import typer

from kinrec.cli.console import console, emit_json, note
from kinrec.cli.input_options import (
    apply_read_options,
    camera_option,
    depth_scale_option,
    intrinsics_option,
    strict_option,
)
from kinrec.config import load_config, read_config
from kinrec.io import find_scenes, load_frame
from kinrec.segment import METHODS, SegmentConfig, segment
from kinrec.segment.export import segmentation_path, segmentation_record, write_outputs


def _config(path: Path | None, overrides: dict) -> SegmentConfig:
    # Read once (a pipe cannot be read twice); a file without a [segment] table is all segment options.
    file = read_config(path) if path is not None else None
    section = "segment" if file is not None and "segment" in file.tables else None
    # Lengths that must be > 0 (a 0 or negative inlier distance gives a NaN plane, not an error).
    positive = ("z_max", "plane_distance", "height_max", "voxel_leaf", "cluster_tolerance")
    return load_config(SegmentConfig, file, section=section, overrides=overrides, positive=positive)


def command(
    scenes: list[Path] = typer.Argument(..., metavar="SCENE...", help="PCD files, RGB-D pairs or folders."),
    method: str = typer.Option("auto", "--method", "-m", help=f"Segmenter: {', '.join(METHODS)}."),
    out: Path | None = typer.Option(None, "--out", "-o",
                                    help="Write object PCDs, label and overlay PNGs here."),
    json_lines: bool = typer.Option(False, "--json", help="One JSON line per scene instead of tables."),
    config: Path | None = typer.Option(None, "--config", help="TOML file overriding SegmentConfig fields."),
    z_max: float | None = typer.Option(None, "--z-max", help="Far depth limit (m) [1.5]."),
    plane_distance: float | None = typer.Option(None, "--plane-distance",
                                                help="Table inlier distance (m) [0.01]."),
    height_min: float | None = typer.Option(None, "--height-min", help="Objects start this high (m) [0.01]."),
    height_max: float | None = typer.Option(None, "--height-max", help="Objects end this high (m) [0.5]."),
    depth_scale: float | None = depth_scale_option(),
    intrinsics: str | None = intrinsics_option(),
    camera: Path | None = camera_option(),
    strict: bool = strict_option(),
) -> None:
    apply_read_options(depth_scale, intrinsics, camera, strict)
    if method not in METHODS:
        raise typer.BadParameter(f"{method!r} is not one of {', '.join(METHODS)}", param_hint="--method")
    cfg = _config(config, {"z_max": z_max, "plane_distance": plane_distance, "height_min": height_min,
                           "height_max": height_max})
    from kinrec.io.naming import no_scenes_error, output_stems

    files = find_scenes(scenes)
    if not files:
        raise no_scenes_error(scenes)
    for path, (stem, renamed) in zip(files, output_stems(files, by_frame=True)):
        frame = load_frame(path)
        seg = segment(frame, method, cfg)
        written = write_outputs(frame, seg, out, stem) if out is not None else []
        if renamed and out is not None:
            note(f"{path}: outputs named {stem}_* (another input has the same name)")
        if json_lines:
            record = segmentation_record(seg, str(path))
            if written:
                record["written"] = [str(p) for p in written]
            emit_json(record)
        else:
            _print_scene(path, frame, seg, written)


def _print_scene(path: Path, frame, seg, written: list[Path]) -> None:
    from rich.table import Table

    size = f"{frame.shape[1]}x{frame.shape[0]}" if frame.shape else f"{len(frame)} points"
    console.print(f"[bold]{path}[/bold] ({size}): {len(seg.tables)} table(s), {len(seg.objects)} object(s), "
                  f"method {seg.method}, {segmentation_path(seg)}, {seg.ms.get('total', 0.0):.1f} ms")
    if seg.tables:
        t = Table("table", "normal a b c", "d (m)", "inliers", "hull points", box=None, pad_edge=False)
        for i, tab in enumerate(seg.tables):
            a, b, c, d = tab.coefficients
            t.add_row(str(i), f"{a:+.3f} {b:+.3f} {c:+.3f}", f"{d:.3f}", str(tab.n_inliers),
                      str(len(tab.hull)))
        console.print(t)
    if seg.objects:
        t = Table("object", "points", "centroid x y z (m)", "w x d x h (cm)", "bbox u0 v0 u1 v1", "table",
                  box=None, pad_edge=False)
        for o in seg.objects:
            cx, cy, cz = o.centroid
            w, d, h = o.size * 100
            t.add_row(str(o.index), str(o.n_points), f"{cx:+.2f} {cy:+.2f} {cz:.2f}",
                      f"{w:.0f} x {d:.0f} x {h:.0f}", "" if o.bbox is None else " ".join(map(str, o.bbox)),
                      "" if o.table is None else str(o.table))
        console.print(t)
    if written:
        console.print(f"[dim]wrote {len(written)} file(s) to {written[0].parent}[/dim]")

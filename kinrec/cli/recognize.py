"""Find and name objects in scenes against a model database.

Each scene is segmented (table-top), each object described and named by the chosen pipeline
(--method: vfh, the default, gives a 6-DoF pose; see --method below for every registered one).
Exit 1 when nothing was recognised.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import typer

from kinrec.cli.console import console, emit_json, note, plain_table
from kinrec.cli.input_options import (
    apply_read_options,
    camera_option,
    depth_scale_option,
    intrinsics_option,
    strict_option,
)
from kinrec.cli.options import (
    method_models,
    method_option,
    method_overrides,
    min_confidence_option,
    resolve_method,
)
from kinrec.errors import InputError

if TYPE_CHECKING:
    from kinrec.recognize import RecognitionResult


def command(
    scenes: list[Path] = typer.Argument(None, help="Scene files or folders (PCD, RGB-D pairs)."),
    db: Path = typer.Option(..., "--db", help="Model database (HDF5) made by `kinrec train`."),
    method: str | None = method_option(),
    no_segment: bool = typer.Option(False, "--no-segment", help="Each input is already one object."),
    segment_method: str = typer.Option("auto", "--segment", help="Segmentation: auto, plane or tables."),
    k: int | None = typer.Option(None, "--k", help="kNN neighbours (vfh: 5) / hypotheses (fpfh-hue: 1); "
                                 "for methods whose config has a k."),
    unknown_distance: float | None = typer.Option(
        None, "--unknown-distance", help="fpfh-hue: chi-square above which an object is unknown "
        "(default: calibrated from the database)."),
    min_confidence: float | None = min_confidence_option(),
    config: Path | None = typer.Option(
        None, "--config", help="TOML file: the method's table (\\[vfh], \\[fpfh_hue], ...), \\[describe], "
        "\\[segment]."),
    out: Path | None = typer.Option(None, "--out", help="Write <stem>_overlay.png and <stem>_labels.png."),
    json_out: bool = typer.Option(False, "--json", help="JSON Lines: one line per object."),
    device: str | None = typer.Option(None, "--device", help="OpenNI2 device URI (live)."),
    oni: Path | None = typer.Option(None, "--oni", help="OpenNI2 recording (.oni) to play back."),
    frames: int | None = typer.Option(None, "--frames", help="Stop a stream after this many frames."),
    vote: int = typer.Option(1, "--vote", help="Multi-frame voting window for streams."),
    depth_scale: float | None = depth_scale_option(),
    intrinsics: str | None = intrinsics_option(),
    camera: Path | None = camera_option(),
    strict: bool = strict_option(),
) -> None:
    apply_read_options(depth_scale, intrinsics, camera, strict)
    from kinrec.config import read_config
    from kinrec.recognize import get_method, load_method_configs, make_recognizer

    method = resolve_method(method)  # an unknown name fails before the database is read
    spec = get_method(method)
    file = read_config(config) if config is not None else None  # once: it may be a pipe
    overrides = method_overrides(spec.config, {"k": k, "unknown_distance": unknown_distance,
                                               "min_confidence": min_confidence})
    models = method_models(spec, db, spec.load_config(file, overrides))
    cfgs = load_method_configs(method, file, models.stats, overrides)
    spec.check_models(models, db)
    recognizer = make_recognizer(method, models, cfgs.pipeline, describe=cfgs.describe,
                                 segment_method=segment_method, segment_config=cfgs.segment)
    if device is not None or oni is not None:
        from kinrec.cli.stream import recognize_stream

        raise typer.Exit(recognize_stream(recognizer, device=device, oni=oni, frames=frames, vote=vote,
                                          json_out=json_out))
    if not scenes:
        raise InputError("give scene files, or --device / --oni for a stream")
    from kinrec.io import find_scenes, load_frame
    from kinrec.recognize.output import write_recognition_images

    any_known = False
    from kinrec.io.naming import no_scenes_error, output_stems

    files = find_scenes(scenes)
    if not files:
        raise no_scenes_error(scenes)
    for path, (stem, renamed) in zip(files, output_stems(files, by_frame=True)):
        frame = load_frame(path)
        result = recognizer.recognize(frame, segment=not no_segment)
        any_known |= any(d.known for d in result.detections)
        if out is not None:
            write_recognition_images(out, stem, frame, result)
            if renamed:
                note(f"{path}: outputs named {stem}_* (another input has the same name)")
        if json_out:  # "scene" is the input path, as segment's
            if not result.detections:
                emit_json({"scene": str(path), "index": None, "ms": result.ms})
            for det in result.detections:
                rec = det.to_json(str(path))
                rec["ms"] = {**rec["ms"], **{f"frame_{k}": round(v, 3) for k, v in result.ms.items()}}
                emit_json(rec)
        else:
            _print_scene(stem, result)
    raise typer.Exit(0 if any_known else 1)


def _print_scene(stem: str, result: RecognitionResult) -> None:
    # No vertical rules and no empty colour column: the table fits an 80-column pipe unwrapped.
    table = plain_table(f"{stem}: {len(result.detections)} objects, {result.ms.get('total', 0):.0f} ms")
    with_colour = any(d.color for d in result.detections)
    cols = ["#", "name", "category"] + (["colour"] if with_colour else []) + [
        "distance", "conf.", "centroid (m)", "size (cm)"]
    for col in cols:
        table.add_column(col, no_wrap=True, justify="right" if col in ("#", "distance", "conf.") else "left")
    for d in result.detections:
        style = "green" if d.known else "red"
        row = [str(d.index), f"[{style}]{d.name}[/]", d.category] + ([d.color] if with_colour else []) + [
            f"{d.distance:.1f}", f"{d.confidence:.2f}",
            " ".join(f"{v:+.2f}" for v in d.centroid) if d.centroid is not None else "",
            "×".join(f"{100 * v:.0f}" for v in d.size) if d.size is not None else ""]
        table.add_row(*row)
    console.print(table)

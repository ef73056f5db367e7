"""The options of every command that reads frames: ``--depth-scale``, ``--intrinsics``, ``--camera``,
``--strict``. A command takes the four ``*_option()`` parameters and calls ``apply_read_options``
first; ``kinrec.io.load_frame`` then applies them to every RGB-D frame the command reads."""

from __future__ import annotations

from pathlib import Path

import typer
from typer.models import OptionInfo


def depth_scale_option() -> OptionInfo:
    return typer.Option(None, "--depth-scale", metavar="M",
                        help="Metres per depth unit of RGB-D PNGs (0.001 mm, 0.0001 YCB-Video's 0.1 mm); "
                             "default: the camera file's, else 0.001.")


def intrinsics_option() -> OptionInfo:
    return typer.Option(None, "--intrinsics", metavar="FX,FY,CX,CY",
                        help="Depth-camera intrinsics (pixels), replacing any camera file's.")


def camera_option() -> OptionInfo:
    return typer.Option(None, "--camera", metavar="FILE",
                        help="Camera file for every frame (camera.json, camera_params.json, intrinsics.json, "
                             "ROS camera_info .yaml, BOP scene_camera.json, meta.mat) instead of the one "
                             "found beside each frame.")


def strict_option() -> OptionInfo:
    return typer.Option(False, "--strict",
                        help="Depth that looks like the wrong unit is an error (exit 2), not a warning.")


def apply_read_options(depth_scale: float | None, intrinsics: str | None, camera: Path | None,
                       strict: bool) -> None:
    """Check the four options (one-line ``InputError`` for a bad one) and make them the defaults of
    ``kinrec.io.load_frame`` for this run."""
    from kinrec.errors import InputError
    from kinrec.io.camera import check_depth_scale, parse_intrinsics, read_camera_file
    from kinrec.io.read_options import ReadOptions, use_read_options

    if camera is not None:
        if not camera.is_file():
            raise InputError("camera file not found (--camera)", camera)
        if camera.name != "scene_camera.json":  # BOP's is per frame: read with each frame's id
            read_camera_file(camera)
    use_read_options(ReadOptions(
        depth_scale=None if depth_scale is None else check_depth_scale(depth_scale),
        intrinsics=None if intrinsics is None else parse_intrinsics(intrinsics),
        camera=camera, strict=strict))

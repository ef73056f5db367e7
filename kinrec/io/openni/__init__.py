"""Live RGB-D frames from an OpenNI2 device or ``.oni`` recording, as ``kinrec.frame.Frame``.

Uses the real OpenNI2 runtime (Debian ``libopenni2-0``: the PrimeSense, ONI-file and ``Dummy``
drivers; a Kinect v1 needs libfreenect's OpenNI2 driver, see the README (With a Kinect)) through the ``openni``
Python bindings::

    with OpenNISource(uri="Dummy") as src:          # or OpenNISource(oni="take.oni"), or no argument
        for frame in src.frames(100):
            ...                                     # organised (H*W, 3) float32 metres, NaN = no reading

The package is split by responsibility: ``_runtime`` (library and driver discovery, the private
runtime directory, initialisation), ``_oni`` (ONI recording files), ``_source`` (devices, modes,
``OpenNISource``: raw frames -> ``Frame``). Import the names from here.

Runtime notes (each found on Debian's OpenNI2 2.2.0.33, and each handled here):

* The bindings look for ``libOpenNI2.so`` but Debian ships only ``libOpenNI2.so.0``, and the runtime
  loads drivers from ``<directory of the library as loaded>/OpenNI2/Drivers/lib*.so.0`` (the ini file
  is read from ``/etc/openni2/OpenNI.ini`` whatever the directory). ``runtime_dir()`` therefore builds
  a private directory of symlinks (the library, the system drivers, and any libfreenect driver found,
  renamed to the ``.so.0`` pattern) in the user cache and initialises the bindings from it.
* ``Dummy`` is never enumerated; it opens only by its URI. It streams 320x240 depth (mm) and RGB at
  30 fps, frame indices from 1, timestamps in steps of 33 000 us, no field of view, no registration.
* Its streams stop their thread asynchronously: destroying a stream less than one frame period after
  stopping it, or stopping it before its thread has started, crashes the process (SIGSEGV) at
  shutdown. ``close()`` waits accordingly, and closes recorder -> streams -> device -> runtime in that
  order on every path; an ``atexit`` hook closes sources left open, before the bindings' own
  ``atexit`` unload (which would crash on them).
* The ONI-file driver drops every frame of a stream whose recording has no cropping property, which
  the recorder writes only for devices that support cropping (Dummy does not). ``record`` /
  ``record_oni`` add a "cropping off" property to such files (``make_oni_playable``) so they play.
* The ONI-file driver's seek command never returns on such recordings, so ``start=N`` skips N frames
  by reading them at full speed instead.
"""

from kinrec.io.openni._oni import make_oni_playable
from kinrec.io.openni._runtime import (
    DEFAULT_MODE_SIZE,
    DEPTH_SCALE,
    DUMMY_URI,
    DeviceNotFound,
    OpenNIUnavailable,
    StreamStopped,
    runtime_dir,
)
from kinrec.io.openni._source import (
    CaptureStats,
    DeviceInfo,
    OpenNISource,
    RawFrame,
    StreamMode,
    intrinsics_from_fov,
    list_devices,
    list_modes,
    oni_frame_count,
    raw_to_frame,
    record_oni,
)

__all__ = [
    "DEFAULT_MODE_SIZE", "DEPTH_SCALE", "DUMMY_URI", "CaptureStats", "DeviceInfo", "DeviceNotFound",
    "OpenNISource", "OpenNIUnavailable", "RawFrame", "StreamMode", "StreamStopped", "intrinsics_from_fov",
    "list_devices", "list_modes", "make_oni_playable", "oni_frame_count", "raw_to_frame", "record_oni",
    "runtime_dir",
]

"""OpenNI2 runtime loading: library and driver discovery, the private runtime directory, the
reference-counted initialisation, and closing every open source before the bindings unload."""

from __future__ import annotations

import atexit
import ctypes.util
import hashlib
import os
import tempfile
import threading
import weakref
from pathlib import Path
from typing import Any

from kinrec.errors import InputError

DUMMY_URI = "Dummy"
DEFAULT_MODE_SIZE = (640, 480, 30)
DEPTH_SCALE = 0.001  # metres per unit of OpenNI's DEPTH_1_MM format

# Where Debian (and a typical source install) put the runtime and drivers.
_LIB_DIRS = ("/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib", "/usr/local/lib")
_EXTRA_DRIVER_DIRS = ("/usr/local/lib/OpenNI2-FreenectDriver", "/usr/local/lib64/OpenNI2-FreenectDriver",
                      "/usr/lib/OpenNI2-FreenectDriver", "/usr/local/lib/OpenNI2/Drivers")


class OpenNIUnavailable(InputError):
    """The OpenNI2 runtime or the ``openni`` Python bindings are not installed."""


class DeviceNotFound(InputError):
    """No device at the URI (or none at all); the message lists what was found."""


class StreamStopped(InputError):
    """A stream stopped delivering frames (device unplugged, or the stream stalled)."""


# ----------------------------------------------------------------------------- runtime

_atexit_ordered = False


def _bindings():
    global _atexit_ordered
    try:
        from openni import openni2
    except ImportError as exc:
        raise OpenNIUnavailable(f"the 'openni' Python bindings are not installed ({exc}); "
                                "pip install openni") from None
    if not _atexit_ordered:
        # atexit runs last-in first-out: closing our sources must come before the bindings' unload.
        atexit.unregister(_close_open_sources)
        atexit.register(_close_open_sources)
        _atexit_ordered = True
    return openni2


def _find_library() -> Path | None:
    for env in ("OPENNI2_REDIST64", "OPENNI2_REDIST"):
        folder = os.environ.get(env)
        if folder and (Path(folder) / "libOpenNI2.so").is_file():
            return Path(folder) / "libOpenNI2.so"
    for folder in _LIB_DIRS:
        for name in ("libOpenNI2.so.0", "libOpenNI2.so"):
            if (Path(folder) / name).is_file():
                return Path(folder) / name
    found = ctypes.util.find_library("OpenNI2")
    if found:
        for folder in _LIB_DIRS:
            if (Path(folder) / found).exists():
                return Path(folder) / found
    return None


def _driver_files(lib: Path) -> list[tuple[str, Path]]:
    """(name in the private Drivers dir, real file) for every driver to load."""
    drivers: dict[str, Path] = {}
    system = lib.parent / "OpenNI2" / "Drivers"
    if system.is_dir():
        for f in sorted(system.iterdir()):
            if f.name.startswith("lib") and ".so" in f.name:
                drivers[f.name.split(".so")[0] + ".so.0"] = f.resolve()
    extra = [d for d in os.environ.get("KINREC_OPENNI2_DRIVERS", "").split(os.pathsep) if d]
    for folder in (*_EXTRA_DRIVER_DIRS, *extra):
        p = Path(folder)
        if p.is_dir():
            for f in sorted(p.iterdir()):
                if f.name.startswith("lib") and ".so" in f.name:
                    drivers.setdefault(f.name.split(".so")[0] + ".so.0", f.resolve())
    return sorted(drivers.items())


def _cache_root() -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "kinrec" / "openni2"
    try:
        base.mkdir(parents=True, exist_ok=True)
        if os.access(base, os.W_OK):
            return base
    except OSError:
        pass
    base = Path(tempfile.gettempdir()) / f"kinrec-openni2-{os.getuid()}"
    base.mkdir(parents=True, exist_ok=True)
    return base


def runtime_dir() -> Path:
    """The directory to initialise the bindings from (holds ``libOpenNI2.so`` and ``OpenNI2/Drivers``).

    A vendor redistributable named by ``$OPENNI2_REDIST64`` / ``$OPENNI2_REDIST`` is used as it is;
    otherwise a private directory of symlinks to the system runtime is built (once per set of
    drivers) in the user cache. Raises ``OpenNIUnavailable`` when no runtime is installed.
    """
    lib = _find_library()
    if lib is None:
        raise OpenNIUnavailable("the OpenNI2 runtime (libOpenNI2) is not installed; "
                                "apt-get install libopenni2-0")
    if lib.name == "libOpenNI2.so" and (lib.parent / "OpenNI2" / "Drivers").is_dir() and \
            lib.parent not in {Path(d) for d in _LIB_DIRS}:
        return lib.parent
    drivers = _driver_files(lib)
    if not drivers:
        raise OpenNIUnavailable(f"no OpenNI2 drivers found beside {lib} (expected "
                                f"{lib.parent / 'OpenNI2' / 'Drivers'})")
    key = hashlib.sha1(repr((str(lib.resolve()), drivers)).encode()).hexdigest()[:12]
    target = _cache_root() / f"rt-{key}"
    if (target / "libOpenNI2.so").exists():
        return target
    staging = Path(tempfile.mkdtemp(prefix=".rt-", dir=target.parent))
    (staging / "libOpenNI2.so").symlink_to(lib.resolve())
    (staging / "OpenNI2" / "Drivers").mkdir(parents=True)
    for name, real in drivers:
        (staging / "OpenNI2" / "Drivers" / name).symlink_to(real)
    try:
        staging.rename(target)
    except OSError:  # another process built it first
        for p in sorted(staging.rglob("*"), reverse=True):
            p.unlink() if p.is_symlink() or p.is_file() else p.rmdir()
        staging.rmdir()
    return target


_runtime_lock = threading.RLock()
_runtime_users = 0


def _acquire_runtime():
    """Initialise OpenNI2 (reference counted); returns the bindings module."""
    global _runtime_users
    openni2 = _bindings()
    with _runtime_lock:
        if not openni2.is_initialized():
            directory = runtime_dir()
            try:
                openni2.initialize([str(directory)])
            except Exception as exc:  # InitializationError, OSError from ctypes
                raise OpenNIUnavailable(f"OpenNI2 could not be initialised from {directory}: "
                                        f"{' '.join(str(exc).split())}") from None
        _runtime_users += 1
    return openni2


def _release_runtime() -> None:
    """One user fewer. The runtime itself stays initialised until the process exits (the bindings'
    own ``atexit`` unloads it, after ours has closed every source): initialising OpenNI2 a second
    time in one process, after the ONI-file driver has played a recording, crashes in
    ``oniInitialize`` (it signals a thread of the first session that no longer exists) when the
    second session starts in another thread."""
    global _runtime_users
    with _runtime_lock:
        _runtime_users -= 1


def _text(value: Any) -> str:
    return value.decode(errors="replace") if isinstance(value, bytes) else str(value)



# Every open source, so that ``_close_open_sources`` can close them at exit (see ``_bindings``).
_open_sources: weakref.WeakSet[Any] = weakref.WeakSet()


def _close_open_sources() -> None:
    """Close the sources a program left open, properly, before the bindings unload the runtime."""
    for src in list(_open_sources):
        try:
            src.close()
        except Exception:
            pass

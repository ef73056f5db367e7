"""kinrec.config.load_config reads TOML from files and pipes (``--config <(...)``), bounded."""

from __future__ import annotations

import contextlib
import os
import threading
from dataclasses import dataclass

import pytest

from kinrec.config import CONFIG_LIMIT, load_config
from kinrec.errors import InputError


@dataclass(frozen=True)
class _Cfg:
    k: int = 5


def _fifo(tmp_path, data: bytes):  # noqa: ANN001, ANN202
    fifo = tmp_path / "config.toml"
    os.mkfifo(fifo)

    def feed() -> None:
        with open(fifo, "wb") as f, contextlib.suppress(BrokenPipeError):
            f.write(data)

    thread = threading.Thread(target=feed, daemon=True)
    thread.start()
    return fifo, thread


def test_a_config_from_a_pipe(tmp_path) -> None:  # noqa: ANN001
    fifo, thread = _fifo(tmp_path, b"[m]\nk = 7\n")
    assert load_config(_Cfg, fifo, section="m").k == 7
    thread.join(5)


def test_an_endless_pipe_stops_at_the_limit(tmp_path) -> None:  # noqa: ANN001
    fifo, thread = _fifo(tmp_path, b"#" * (CONFIG_LIMIT + 10))
    with pytest.raises(InputError, match="too large for a TOML config file") as err:
        load_config(_Cfg, fifo, section="m")
    assert str(fifo) in str(err.value)
    thread.join(5)


def test_every_table_of_one_piped_config_is_read(tmp_path) -> None:  # noqa: ANN001
    """``recognize --config <(...)`` takes the method's, ``[describe]`` and ``[segment]`` tables from one
    pipe: read once, since a second open of a FIFO waits for a writer that never comes."""
    from kinrec.recognize.registry import load_method_configs

    fifo, thread = _fifo(tmp_path, b"[vfh]\nk = 3\n[segment]\nz_max = 1.25\n")
    configs = load_method_configs("vfh", fifo)
    assert (configs.pipeline.k, configs.segment.z_max) == (3, 1.25)
    thread.join(5)
    assert not thread.is_alive()

"""A worker process of ``render_views``: renders the views whose numbers it takes from a shared pipe.

Started by ``kinrec.render.views.ViewWorkers`` (not by hand) as ``python -m kinrec.render.view_worker
FD``, FD the read end of the pipe of view numbers that the parent and every worker take from
(``take_view``); the pickled ``ViewJob`` comes on standard input, once the worker has imported what
it needs (so a worker started ahead of its job is ready when the job comes). A fresh interpreter
rather than a fork, because Embree's TBB threads do not survive a fork. Prints
``kinrec-view i stem render_s write_s`` for each view it has written and ``kinrec-error MESSAGE``
(exit 2) for an input error such as a full disk; dies with its parent.
"""

from __future__ import annotations

import pickle
import sys

import open3d  # noqa: F401 - imported while the job is on its way (the ray casting needs it)

from kinrec.errors import InputError
from kinrec.render.raycast import MeshScene
from kinrec.render.views import render_view, take_view
from kinrec.workers import die_with_parent


def main(argv: list[str]) -> int:
    die_with_parent()
    fd = int(argv[0])
    data = sys.stdin.buffer.read()
    if not data:  # the parent gave up before sending a job
        return 0
    job = pickle.loads(data)
    scene = MeshScene(job.placed)
    scene.build()
    try:
        while (i := take_view(fd)) is not None:
            stem, t_render, t_write = render_view(job, scene, i)
            print(f"kinrec-view {i} {stem} {t_render:.6f} {t_write:.6f}", flush=True)
    except InputError as exc:
        print(f"kinrec-error {exc}", flush=True)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

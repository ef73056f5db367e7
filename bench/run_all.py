"""Run every benchmark under bench/ and assemble BENCHMARKS.md (``make bench``)."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, ROOT, machine, now  # noqa: E402

ORDER = ["notes", "cli", "io", "segment", "render", "features", "db", "scale", "train", "recognize_views",
         "recognize_scenes", "hough2d", "stages", "fused", "evaluate", "memory", "capture"]


def main() -> None:
    only = sys.argv[1:]
    for name in ORDER:
        if only and name not in only:
            continue
        if not (Path(__file__).parent / f"bench_{name}.py").exists():
            continue
        print(f"== bench_{name}", flush=True)
        importlib.import_module(f"bench_{name}").main()
    parts = [f"# kinrec benchmarks\n\nAssembled {now()} on {machine()} by `make bench`. Each section "
             "gives the date and machine it was measured on; PCL 1.13 figures come from "
             "`../shared/reference/` (same data, a 2-core Xeon VM).\n"]
    for name in ORDER:
        section = RESULTS / f"{name}.md"
        if section.exists():
            parts.append(section.read_text())
    (ROOT / "BENCHMARKS.md").write_text("\n".join(parts))
    print(f"wrote {ROOT / 'BENCHMARKS.md'}")


if __name__ == "__main__":
    main()

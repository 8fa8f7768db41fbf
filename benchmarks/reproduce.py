"""``mjfuzzy reproduce``'s time with its figures drawn in this process and by a pool of
worker processes beside the simulations (``figure_workers``), measured in the same run.

Run: ``python benchmarks/reproduce.py [--repeats N]`` (each repeat runs reproduce twice;
about 25 s per repeat on 2 cores). Prints the medians, their ratio and whether the two
ways wrote the same bytes (they must).
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import sys
import tempfile
import time
from pathlib import Path

from mjfuzzy.studies.reproduce import reproduce


def _digest(root: Path) -> dict:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in root.rglob("*") if p.is_file() and p.suffix in (".png", ".md")}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    times = {0: [], None: []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            for workers in times:  # alternate, so drift on a shared machine hits both
                out = Path(tmp) / f"{workers}-{r}"
                t = time.perf_counter()
                reproduce(out, log=lambda s: None, figure_workers=workers)
                times[workers].append(time.perf_counter() - t)
        same = _digest(Path(tmp) / "0-0") == _digest(Path(tmp) / "None-0")
    serial, pooled = (statistics.median(times[w]) for w in (0, None))
    print(f"reproduce, figures in this process: {serial:.1f} s (median of {args.repeats})")
    print(f"reproduce, figures by the pool:     {pooled:.1f} s")
    print(f"ratio serial / pool: {serial / pooled:.2f}; same files: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())

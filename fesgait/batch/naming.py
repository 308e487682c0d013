"""Output file names of a batch: ``<trajectory stem>.<subject stem>.h5``, unique within the run.

A stem shared by two files of the run (``day1/walk.csv`` and ``day2/walk.csv``; compared without regard to case,
for case-insensitive file systems) gets ``-`` and the first 8 hex digits of the SHA-256 of the file's path
relative to the plan's folder, so the name does not depend on the order of the files and stays the same when the
whole study folder moves.  The name is only where a result goes: whether a result is up to date is decided from
its provenance (:mod:`fesgait.batch.resume`).
"""

from __future__ import annotations

import hashlib
import os
from collections import Counter
from collections.abc import Iterable, Sequence
from pathlib import Path

#: Hex digits of the path hash that tell colliding stems apart.
HASH_DIGITS = 8


def _path_tag(path: Path, base_dir: Path) -> str:
    try:
        key = Path(os.path.relpath(path, base_dir)).as_posix()
    except ValueError:  # another drive (Windows)
        key = path.as_posix()
    return hashlib.sha256(key.encode("utf-8")).hexdigest()[:HASH_DIGITS]


def unique_stems(paths: Iterable[Path], base_dir: Path) -> dict[Path, str]:
    """A stem per file, with a path hash appended where two files of ``paths`` share a stem."""
    files = list(dict.fromkeys(paths))
    counts = Counter(p.stem.casefold() for p in files)
    return {p: p.stem if counts[p.stem.casefold()] == 1 else f"{p.stem}-{_path_tag(p, base_dir)}" for p in files}


def output_names(pairs: Sequence[tuple[Path, Path]], base_dir: Path) -> list[str]:
    """File name of each ``(subject, trajectory)`` pair's result, unique (without regard to case) within ``pairs``.

    Parameters
    ----------
    pairs
        ``(subject file, trajectory file)`` per pair, each pair once.
    base_dir
        The plan's folder (the hashes of colliding stems are of paths relative to it).
    """
    subjects = unique_stems((s for s, _ in pairs), base_dir)
    trajectories = unique_stems((t for _, t in pairs), base_dir)
    names = [f"{trajectories[t]}.{subjects[s]}" for s, t in pairs]
    # Dots inside stems can still make two pairs meet ("a.b" + "c" and "a" + "b.c"): tag those with the pair.
    counts = Counter(n.casefold() for n in names)
    return [f"{n}-{_path_tag(s, base_dir)}{_path_tag(t, base_dir)}.h5" if counts[n.casefold()] > 1 else f"{n}.h5"
            for n, (s, t) in zip(names, pairs, strict=True)]

"""Output directories of the demo, the reproduction and the command line.

A bad directory (not a path, empty, an existing file, a path under a file,
not writable) is refused before anything is computed.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

__all__ = ["out_dir_problem", "check_out_dir"]


def out_dir_problem(out: str) -> str | None:
    """Why ``out`` cannot be an output directory (None if it can).

    Creates the directory (as the run would) and a probe file in it.

    Parameters
    ----------
    out : str
        The directory.

    Returns
    -------
    str or None
        The problem, in words.
    """
    if not out.strip():
        return f"must name a directory, got {out!r}"
    path = Path(out)
    for p in (path, *path.parents):
        if p.exists() and not p.is_dir():
            return (f"{str(p)!r} is a file, not a directory" if p == path else
                    f"{str(path)!r} is under {str(p)!r}, which is a file")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".ltvgeo-probe-"):
            pass
    except OSError as exc:
        return f"{str(path)!r} is not writable ({exc.strerror or exc})"
    return None


def check_out_dir(out: Any, name: str = "out") -> Path:
    """``out`` as a Path of a writable directory (created), else an error.

    Parameters
    ----------
    out : str or os.PathLike
    name : str, optional
        Argument name for messages.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    TypeError
        Not a str or path.
    ValueError
        Empty, a file, under a file, or not writable.
    """
    if not isinstance(out, (str, os.PathLike)):
        raise TypeError(f"{name} must be a directory name (str or os.PathLike), got "
                        f"{type(out).__name__}")
    out = os.fsdecode(os.fspath(out))
    problem = out_dir_problem(out)
    if problem:
        raise ValueError(f"{name}: {problem}")
    return Path(out)

"""Checks the command-line tools share (ROS-free): each refuses a bad argument before any
work starts, with a one-line reason (the tool then exits 2)."""

from __future__ import annotations

from collections.abc import Callable, Iterable
import contextlib
import math
import os
from pathlib import Path


def output_problem(path: Path | str, flag: str, make_dirs: bool = False) -> str | None:
    """Why ``path`` cannot be written, or None. Without ``make_dirs`` its folder must exist;
    with it, the nearest existing folder must be writable (the tool creates the rest)."""
    path = Path(path)
    if path.is_dir() and not make_dirs:
        return f'{flag}: {path} is a folder, not a file'
    if path.exists() and not os.access(path, os.W_OK):
        return f'{flag}: {path} is not writable'
    parent = path.parent if not (make_dirs and path.is_dir()) else path
    if not make_dirs and not parent.is_dir():
        return f'{flag}: the folder {parent} does not exist'
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        return f'{flag}: {parent} is a file, not a folder'
    if not os.access(parent, os.W_OK | os.X_OK):
        return f'{flag}: the folder {parent} is not writable'
    return None


def finite_problem(values: Iterable[float] | None, flag: str) -> str | None:
    """Why the numbers given to ``flag`` are refused (not all finite), or None."""
    if values is None:
        return None
    values = list(values)
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
        return f'{flag} must be finite numbers, got {" ".join(str(v) for v in values)}'
    return None


def _number(text: str, cast: type) -> float:
    try:
        value = cast(text)
    except ValueError:
        what = 'an integer' if cast is int else 'a number'
        raise ValueError(f'not {what}: {text[:40]!r}') from None
    if not math.isfinite(value):
        raise ValueError(f'must be a finite number, got {text}')
    return value


def _typed(cast: type, low: float, high: float = math.inf, low_open: bool = False,
           what: str = ''):
    """An argparse ``type`` that takes a finite number in a range; refuses with the range."""
    import argparse

    def parse(text: str):
        try:
            value = _number(text, cast)
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err)) from None
        if (value <= low if low_open else value < low) or value > high:
            lo = '(' if low_open else '['
            raise argparse.ArgumentTypeError(
                f'must be {what or "a number"} in {lo}{low:g}, {high:g}], got {text}')
        return value

    parse.__name__ = what or cast.__name__
    return parse


positive_int = _typed(int, 1, what='an integer')
nonnegative_int = _typed(int, 0, what='an integer')
positive_float = _typed(float, 0.0, low_open=True, what='a number')
nonnegative_float = _typed(float, 0.0, what='a number')
finite_float = _typed(float, -math.inf, what='a finite number')
share = _typed(float, 0.0, 1.0, what='a share')


def integer_in(low: int, high: int):
    """An argparse ``type``: an integer in [low, high], refused with the range otherwise."""
    return _typed(int, low, high, what='an integer')


def write_atomically(path: Path | str, write: Callable[[Path], None]) -> None:
    """Have ``write`` write a temporary file beside ``path``, then rename it to ``path``: a
    full disk or an interruption leaves the old file (or none), never a truncated one. An
    OSError of ``write`` or the rename propagates, with the temporary file removed."""
    import tempfile
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f'.{path.stem}.', suffix=path.suffix or '.tmp',
                               dir=path.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise

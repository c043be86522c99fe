"""Writes that stay where we put them, and reads of files we did not write: never through a link,
never into (or from) a fifo or device.

A run folder, sweep folder or report folder may come from someone else; a name or link inside it is data,
not a place to write. Pathlib and ``open`` follow links, so every write of ours goes through here.
"""

from __future__ import annotations

import errno
import json
import os
import re
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import yaml

from tb3rl.errors import UserInputError


class UnsafePathError(UserInputError):
    """A path where we would write is a link, a fifo or a device."""


_WRITE_FLAGS = {
    "w": os.O_WRONLY | os.O_CREAT | os.O_TRUNC,
    "a": os.O_WRONLY | os.O_CREAT | os.O_APPEND,
}


def open_for_writing(path: Path, mode: str = "w") -> IO[Any]:
    """``open(path, mode)`` for ``w``, ``a``, ``wb`` or ``ab`` that never follows a link nor blocks on a
    fifo: a run folder someone sent may hold either where we write (one line, nothing written)."""
    flags = _WRITE_FLAGS[mode[0]] | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
    try:
        fd = os.open(path, flags, 0o666)
    except OSError as error:
        if error.errno in (errno.ELOOP, errno.ENXIO, errno.EISDIR):
            raise UnsafePathError(
                f"'{path}' is not a regular file (a link, device or folder); {_NOT_WRITTEN}"
            ) from None
        raise
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise UnsafePathError(f"'{path}' is not a regular file; {_NOT_WRITTEN}")
    os.set_blocking(fd, True)
    return os.fdopen(fd, mode)


def read_regular_text(path: Path, limit: int) -> str:
    """The UTF-8 text of a regular file of at most ``limit`` bytes, opened without following a link
    and without blocking on a fifo (a published table someone sent is data, not a pointer)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as error:
        if error.errno == errno.ELOOP:
            raise UnsafePathError(f"'{path}' is a link (expected a regular file)") from None
        raise
    with os.fdopen(fd, "rb") as handle:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise UnsafePathError(f"'{path}' is not a regular file")
        data = handle.read(limit + 1)
    if len(data) > limit:
        raise UserInputError(f"'{path}' is over {limit} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise UserInputError(f"'{path}' is not UTF-8 text ({error.reason} at byte {error.start})") from None


MAX_JSON_BYTES = 64 << 20  # a run's largest JSON, trajectories.json of 100 trials, is under 1 MiB


def read_json(path: Path, limit: int = MAX_JSON_BYTES) -> Any:
    """A JSON file read as ``read_regular_text`` reads; a file that is not JSON is a ``UserInputError``
    naming the line and column (``json``'s own message), never quoting the file."""
    text = read_regular_text(path, limit)
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise UserInputError(f"'{path}' is not JSON (at line {error.lineno}, column {error.colno})") from None
    except RecursionError:
        raise UserInputError(f"'{path}' nests too deep to be ours") from None


MAX_YAML_DEPTH = 16  # a world nests 5 levels (obstacles, an obstacle, its points, a point)
MAX_YAML_EVENTS = 100_000  # parser events (nodes and their ends): 1000 boxes are about 20,000


def parse_yaml(text: str, what: str, error: type[UserInputError] = UserInputError) -> Any:
    """``yaml.safe_load`` without anchors and aliases, at most MAX_YAML_DEPTH levels and MAX_YAML_EVENTS
    nodes: a nest of aliases (an "alias bomb") expands into gigabytes in whatever walks it afterwards.
    Errors say where, not what (the text may be another file's lines) and begin with ``what``."""
    try:
        _check_events(yaml.parse(text, Loader=yaml.SafeLoader), what, error)
        return yaml.safe_load(text)
    except yaml.YAMLError as problem:
        mark = getattr(problem, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise error(f"{what} is not valid YAML{at}") from None


def _check_events(events: Iterator[Any], what: str, error: type[UserInputError]) -> None:
    """The bounds, checked on the parser's events before anything is built (building is recursive and slow)."""
    depth = 0
    for count, event in enumerate(events):
        if isinstance(event, yaml.AliasEvent):
            raise error(f"{what} uses YAML aliases (*name), which it may not")
        depth += isinstance(event, yaml.CollectionStartEvent) - isinstance(event, yaml.CollectionEndEvent)
        if depth > MAX_YAML_DEPTH:
            raise error(f"{what} nests deeper than {MAX_YAML_DEPTH} levels")
        if count >= MAX_YAML_EVENTS:
            raise error(f"{what} holds more than {MAX_YAML_EVENTS} YAML nodes")


_NOT_WRITTEN = "tb3rl writes only regular files of its own in a run folder (remove it or choose another folder)"


def refuse_links(folder: Path) -> None:
    """Every entry under ``folder`` is a regular file or a folder, not a link, fifo or device: every
    later write (ours, TorchRL's CSV logger, matplotlib's) then stays inside the folder. The folder
    itself may be a link: its path is what the user typed."""
    if not folder.is_dir():
        return
    for name in OUR_FOLDERS:
        if os.path.lexists(folder / name) and not (folder / name).is_dir():
            raise UnsafePathError(f"run folder '{folder}': '{name}' is not a folder; {_NOT_WRITTEN}")
    for root, dirs, files in os.walk(folder):  # does not descend into links to folders
        for name in (*dirs, *files):
            mode = os.lstat(os.path.join(root, name)).st_mode
            if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
                entry = Path(root, name).relative_to(folder)
                shown_entry = f"'{entry}'" if _ENTRY.fullmatch(str(entry)) else "an entry"
                raise UnsafePathError(f"run folder '{folder}': {shown_entry} is a link or a device; {_NOT_WRITTEN}")


OUR_FOLDERS = (".hydra", "csv", "evaluations", "video")  # the folders tb3rl makes in a run or evaluation folder
_ENTRY = re.compile(r"[A-Za-z0-9_.=,+-]{1,80}(/[A-Za-z0-9_.=,+-]{1,80}){0,8}")  # names we could have written


def write_text_atomic(path: Path, text: str) -> None:
    """Temporary file (never through a link), fsync, rename over ``path`` (which replaces a link, not its target)."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open_for_writing(tmp, "w") as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())
    try:
        os.replace(tmp, path)
    except IsADirectoryError:
        tmp.unlink()
        raise UnsafePathError(f"'{path}' is a folder; {_NOT_WRITTEN}") from None

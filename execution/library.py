"""The program library: recorded programs (§3.3's task database) persisted as readable JSON.

A program is a named sequence of primitives (Table 3), made by programming by doing and
extended by online modification (§3.2). On disk the library is one JSON file::

    {
      "format": "cye-program-library",
      "schema_version": 1,
      "programs": [
        {
          "name": "One",
          "revision": 1,
          "steps": [
            {"kind": "goto", "x": 2.0, "y": 1.5},
            {"kind": "goto", "x": 4.0, "y": 1.5}
          ]
        }
      ]
    }

Steps are `Primitive.to_dict()` dicts (`cye.types.primitive_from_dict` reads them back);
``revision`` counts the changes of a program (1 when stored, +1 per online modification).
Names are looked up case- and space-insensitively ("program one" finds "One").

Durability: `ProgramLibrary.save` writes atomically (a temp file in the same directory,
flush + fsync, ``os.replace``, then fsync of the directory), so a crash or kill during a write
leaves either the old or the new file, never a torn one. A file that is not a valid library
(bad JSON, wrong format, a newer schema, a bad step) raises `CorruptLibraryError` naming the
file and the problem; it is never overwritten: `save` refuses to replace it, and
``ProgramLibrary.open(path, quarantine=True)`` moves it aside (``<name>.corrupt-N``) instead of
discarding it. A killed writer may leave a stale ``.<name>.*.tmp`` beside the file; it is
ignored when loading.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cye.types import Primitive, primitive_from_dict

__all__ = [
    "FORMAT",
    "SCHEMA_VERSION",
    "CorruptLibraryError",
    "LibraryError",
    "Program",
    "ProgramLibrary",
    "atomic_write_text",
    "normalize_name",
]

FORMAT = "cye-program-library"
SCHEMA_VERSION = 1
_NOT_IN_PROGRAMS = ("continue", "stop")


class LibraryError(Exception):
    """The program library could not be read or written."""


class CorruptLibraryError(LibraryError):
    """The library file exists but is not a library this version can read; it is left alone."""


def normalize_name(name: str) -> str:
    """The lookup key of a program name: case-folded, inner whitespace collapsed."""
    if not isinstance(name, str):
        raise TypeError(f"a program name must be a str, got {name!r}")
    return " ".join(name.split()).casefold()


@dataclass(frozen=True, slots=True)
class Program:
    """A recorded program (§3.3): a name and its primitives in order, with a revision count."""

    name: str
    steps: tuple[Primitive, ...] = ()
    revision: int = 1

    def __post_init__(self) -> None:
        if not normalize_name(self.name):
            raise ValueError("a program needs a non-empty name")
        steps = tuple(self.steps)
        for i, p in enumerate(steps):
            if not isinstance(p, Primitive):
                raise TypeError(f"program {self.name!r} step {i} is not a primitive: {p!r}")
            if p.kind in _NOT_IN_PROGRAMS:
                raise ValueError(f"program {self.name!r} step {i}: {p.kind!r} is not a step")
        if isinstance(self.revision, bool) or not isinstance(self.revision, int):
            raise TypeError(f"Program.revision must be an int, got {self.revision!r}")
        object.__setattr__(self, "steps", steps)

    @property
    def key(self) -> str:
        """The lookup key of the name (`normalize_name`)."""
        return normalize_name(self.name)

    def with_step(self, index: int, primitive: Primitive) -> Program:
        """A copy with `primitive` inserted before step `index`, revision + 1."""
        if not 0 <= index <= len(self.steps):
            raise IndexError(f"insert index {index} outside 0..{len(self.steps)}")
        steps = self.steps[:index] + (primitive,) + self.steps[index:]
        return Program(self.name, steps, self.revision + 1)

    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready form used in the library file."""
        return {
            "name": self.name,
            "revision": self.revision,
            "steps": [p.to_dict() for p in self.steps],
        }


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Replace `path` by `text` atomically: temp file in the same directory, flush + fsync,
    ``os.replace``, fsync of the directory. On any error the temp file is removed and `path`
    is untouched."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    _fsync_dir(directory)


def _fsync_dir(directory: Path) -> None:
    try:
        dfd = os.open(directory, os.O_RDONLY)
    except OSError:  # e.g. Windows cannot open a directory
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)


def _parse(text: str, source: str) -> list[Program]:
    """Parse library JSON, or raise CorruptLibraryError saying where and what is wrong."""

    def bad(what: str) -> CorruptLibraryError:
        return CorruptLibraryError(
            f"program library {source} is not readable: {what}. It has not been changed; "
            "repair it, or move it aside (ProgramLibrary.open(..., quarantine=True))."
        )

    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise bad(f"invalid JSON ({err})") from None
    if not isinstance(data, Mapping) or data.get("format") != FORMAT:
        raise bad(f"not a {FORMAT!r} file")
    version = data.get("schema_version")
    if isinstance(version, bool) or not isinstance(version, int):
        raise bad(f"schema_version must be an int, got {version!r}")
    if version > SCHEMA_VERSION:
        raise bad(f"schema_version {version} is newer than this cye reads ({SCHEMA_VERSION})")
    if version < 1:
        raise bad(f"unknown schema_version {version}")
    raw = data.get("programs")
    if not isinstance(raw, list):
        raise bad("'programs' must be a list")
    programs: list[Program] = []
    keys: set[str] = set()
    for i, entry in enumerate(raw):
        where = f"programs[{i}]"
        if not isinstance(entry, Mapping):
            raise bad(f"{where} must be an object")
        name, steps = entry.get("name"), entry.get("steps")
        if not isinstance(name, str) or not normalize_name(name):
            raise bad(f"{where}.name must be a non-empty string")
        if not isinstance(steps, list):
            raise bad(f"{where}.steps must be a list")
        prims = []
        for j, step in enumerate(steps):
            try:
                prims.append(primitive_from_dict(step))
            except (TypeError, ValueError) as err:
                raise bad(f"{where}.steps[{j}]: {err}") from None
        try:
            program = Program(name, tuple(prims), entry.get("revision", 1))
        except (TypeError, ValueError) as err:
            raise bad(f"{where}: {err}") from None
        if program.key in keys:
            raise bad(f"{where}: duplicate program name {name!r}")
        keys.add(program.key)
        programs.append(program)
    return programs


class ProgramLibrary:
    """Named programs, in memory and (with a `path`) on disk as JSON (see module doc).

    Changes (`put`, `insert_step`, `remove`) act in memory; `save` persists them. The executor
    saves after each change and reports a failed save as a warning (the program stays in
    memory).
    """

    def __init__(
        self, programs: Iterable[Program] = (), path: str | os.PathLike[str] | None = None
    ) -> None:
        self.path: Path | None = Path(path) if path is not None else None
        self._programs: dict[str, Program] = {}
        #: What `open` had to do, for the user (e.g. a corrupt file moved aside), else None.
        self.notice: str | None = None
        for p in programs:
            self.put(p)

    # -- loading --------------------------------------------------------------------------------
    @classmethod
    def open(cls, path: str | os.PathLike[str], *, quarantine: bool = False) -> ProgramLibrary:
        """Load the library at `path` (an empty one if the file does not exist yet).

        A corrupt file raises CorruptLibraryError and is left as it is; with
        ``quarantine=True`` it is renamed to ``<name>.corrupt-N`` instead (nothing deleted),
        an empty library is returned and `notice` says where the file went.
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return cls(path=path)
        except UnicodeDecodeError as err:
            error: CorruptLibraryError | None = CorruptLibraryError(
                f"program library {path} is not readable: not UTF-8 text ({err}). It has not "
                "been changed; repair it, or move it aside (ProgramLibrary.open(..., "
                "quarantine=True))."
            )
        except OSError as err:
            raise LibraryError(f"cannot read program library {path}: {err}") from err
        else:
            try:
                return cls(_parse(text, str(path)), path=path)
            except CorruptLibraryError as err:
                error = err
        assert error is not None
        if not quarantine:
            raise error
        aside = _free_name(path)
        os.replace(path, aside)
        _fsync_dir(path.parent if str(path.parent) else Path("."))
        library = cls(path=path)
        library.notice = f"{error} It was moved to {aside}; starting with an empty library."
        return library

    @classmethod
    def from_json(cls, text: str, path: str | os.PathLike[str] | None = None) -> ProgramLibrary:
        """Parse library JSON text (CorruptLibraryError if it is not a valid library)."""
        return cls(_parse(text, str(path) if path is not None else "<text>"), path=path)

    # -- access ---------------------------------------------------------------------------------
    def get(self, name: str) -> Program | None:
        """The program called `name` (case/space-insensitive), or None."""
        return self._programs.get(normalize_name(name))

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and normalize_name(name) in self._programs

    def __len__(self) -> int:
        return len(self._programs)

    def __iter__(self) -> Iterator[Program]:
        return iter(list(self._programs.values()))

    def names(self) -> list[str]:
        """The programs' names, in the order they were first stored."""
        return [p.name for p in self._programs.values()]

    # -- changes (in memory) --------------------------------------------------------------------
    def put(self, program: Program) -> Program:
        """Store `program`, replacing one of the same name (keeping its place in the order)."""
        if not isinstance(program, Program):
            raise TypeError(f"expected a Program, got {program!r}")
        self._programs[program.key] = program
        return program

    def insert_step(
        self, name: str, index: int, primitive: Primitive, *, revision: int | None = None
    ) -> Program:
        """Insert `primitive` before step `index` of program `name` (online modification).

        With `revision`, raise LibraryError unless the program is still at that revision (it
        was re-programmed meanwhile, so `index` may no longer mean the same step).
        """
        program = self.get(name)
        if program is None:
            raise LibraryError(f"no program named {name!r}")
        if revision is not None and program.revision != revision:
            raise LibraryError(
                f"program {program.name!r} changed (revision {program.revision}, "
                f"expected {revision})"
            )
        return self.put(program.with_step(index, primitive))

    def remove(self, name: str) -> Program:
        """Remove and return program `name` (KeyError if there is none)."""
        return self._programs.pop(normalize_name(name))

    # -- persistence ----------------------------------------------------------------------------
    def to_json(self) -> str:
        """The library as JSON text: one line per step, so programs read like lists."""
        lines = ["{", f'  "format": "{FORMAT}",', f'  "schema_version": {SCHEMA_VERSION},']
        if not self._programs:
            lines.append('  "programs": []')
        else:
            lines.append('  "programs": [')
            progs = list(self._programs.values())
            for i, p in enumerate(progs):
                lines.append("    {")
                lines.append(f'      "name": {json.dumps(p.name, ensure_ascii=False)},')
                lines.append(f'      "revision": {p.revision},')
                if p.steps:
                    lines.append('      "steps": [')
                    steps = [json.dumps(s.to_dict()) for s in p.steps]
                    lines.extend(
                        f"        {s}{',' if j < len(steps) - 1 else ''}"
                        for j, s in enumerate(steps)
                    )
                    lines.append("      ]")
                else:
                    lines.append('      "steps": []')
                lines.append("    }" + ("," if i < len(progs) - 1 else ""))
            lines.append("  ]")
        lines.append("}")
        return "\n".join(lines) + "\n"

    def save(self) -> None:
        """Write the library to `path` atomically (see module doc).

        Raises LibraryError without a path, CorruptLibraryError (writing nothing) if the file
        now at `path` is not a valid library, and LibraryError if the write fails (the old
        file is then intact).
        """
        if self.path is None:
            raise LibraryError("this program library has no path to save to")
        self._check_target()
        try:
            atomic_write_text(self.path, self.to_json())
        except OSError as err:
            raise LibraryError(f"cannot save program library {self.path}: {err}") from err

    def _check_target(self) -> None:
        assert self.path is not None
        try:
            text = self.path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return
        except UnicodeDecodeError:
            raise CorruptLibraryError(
                f"refusing to overwrite {self.path}: it is not a program library (not UTF-8)"
            ) from None
        except OSError as err:
            raise LibraryError(f"cannot check program library {self.path}: {err}") from err
        try:
            _parse(text, str(self.path))
        except CorruptLibraryError as err:
            raise CorruptLibraryError(f"refusing to overwrite it: {err}") from None

    def __repr__(self) -> str:
        return f"ProgramLibrary({self.names()!r}, path={str(self.path) if self.path else None!r})"


def _free_name(path: Path) -> Path:
    n = 1
    while True:
        aside = path.with_name(f"{path.name}.corrupt-{n}")
        if not aside.exists():
            return aside
        n += 1

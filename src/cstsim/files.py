"""Files cstsim reads and writes: TOML input, JSON output, and the built-in data
shipped in ``cstsim/data/<kind>``."""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import sys
import tempfile
import time
import tomllib
import uuid
from collections.abc import Mapping
from functools import lru_cache
from importlib import resources
from pathlib import Path

from .errors import CstError, ParameterError
from .text import suggest

# no input file of cstsim nests its tables deeper than three levels
MAX_TABLE_DEPTH = 20


# notes on how input files were read, held back while the command line runs a command
# (printed after it, unless it ends in errors, which stand alone); None: printed at once
HELD_NOTES: list[str] | None = None


def decode_text(raw: bytes, path: str | Path, error: type[ParameterError]) -> str:
    """The text of an input file: UTF-8, else Windows-1252 (as an editor on Windows may
    save a "°C") with a note on stderr; a file that is neither (NUL bytes, bytes that
    Windows-1252 does not define) raises ``error`` naming it."""
    if b"\x00" in raw:
        raise error(f"{path}: not a text file (it holds NUL bytes)")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        at = exc.start
    try:
        text = raw.decode("cp1252")
    except UnicodeDecodeError:
        raise error(
            f"{path}: not text in UTF-8 or Windows-1252 (byte {at}); save it as UTF-8"
        ) from None
    note = f"note: {path} is not UTF-8 (byte {at}); read as Windows-1252 - save it as UTF-8"
    if HELD_NOTES is None:
        print(note, file=sys.stderr)
    else:
        HELD_NOTES.append(note)
    return text


def read_toml(path: str | Path, error: type[ParameterError] = ParameterError) -> dict:
    """The parsed TOML file; a bad or unreadable file raises ``error`` naming it."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror or exc}") from None
    text = decode_text(raw, path, error)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{path}: tables nested too deeply to be a cstsim file") from None


def flatten(table: Mapping, prefix: str = "", depth: int = 0) -> dict[str, object]:
    """Nested TOML tables as one level of dotted keys: ``{"a": {"b": 1}}`` -> ``{"a.b": 1}``."""
    if depth > MAX_TABLE_DEPTH:
        raise ParameterError(
            f"{prefix.rstrip('.')[:80]}...: tables nested more than {MAX_TABLE_DEPTH} deep"
        )
    out: dict[str, object] = {}
    for k, v in table.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, name + ".", depth + 1))
        else:
            out[name] = v
    return out


def out_name(name: str, fallback: str = "run") -> str:
    """A name taken from a file's content (a scenario's, a set's, a study's) as one safe
    component of a path under ``out/``: letters, digits, ``.``, ``_``, ``+`` and ``-``
    only (anything else, ``/`` included, becomes ``_``), no leading dot, at most 100
    characters; so that ``../../x`` or an absolute path never leaves ``out/``."""
    safe = "".join(c if c.isascii() and (c.isalnum() or c in "._+-") else "_" for c in name)
    safe = safe.lstrip(".")[:100]
    return safe or fallback


def is_file(path: str | Path) -> bool:
    """Whether ``path`` is a file; False (not an OSError) for a name too long or
    otherwise impossible."""
    try:
        return Path(path).is_file()
    except (OSError, ValueError):
        return False


def json_number(x: float | None) -> float | None:
    """``x`` as a JSON number: None for NaN, infinite or missing."""
    return None if x is None or not math.isfinite(x) else float(x)


def json_ready(obj):
    """``obj`` with NumPy scalars and arrays made plain and NaN or infinite numbers as None,
    for ``json.dumps(..., allow_nan=False)``."""
    if isinstance(obj, Mapping):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    to_plain = getattr(obj, "tolist", None)  # NumPy arrays and scalars
    if to_plain is not None:
        return json_ready(to_plain())
    if isinstance(obj, bool):
        return obj
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        return json_number(obj)
    return obj


def write_json(path: str | Path, obj) -> None:
    """Write ``obj`` as indented JSON, NaN and infinite numbers as null (:func:`json_ready`)."""
    Path(path).write_text(json.dumps(json_ready(obj), indent=2, allow_nan=False) + "\n")


@lru_cache(maxsize=1)
def data_dir() -> Path:
    """The folder of the data shipped with cstsim (``cstsim/data``)."""
    return Path(str(resources.files("cstsim"))) / "data"


def builtin_names(kind: str, suffix: str = ".toml") -> list[str]:
    """Names of the files shipped in ``cstsim/data/<kind>``."""
    folder = data_dir() / kind
    return sorted(p.name[: -len(suffix)] for p in folder.iterdir() if p.name.endswith(suffix))


def names_a_file(ref: str, suffix: str) -> bool:
    """Whether ``ref`` is a file's name or path (it has the suffix or a directory), not
    a built-in name."""
    return ref.endswith(suffix) or "/" in ref or "\\" in ref


def builtin_path(kind: str, name: str, suffix: str = ".toml") -> Path | None:
    """The shipped file ``cstsim/data/<kind>/<name><suffix>``, or None."""
    name = str(name)
    if names_a_file(name, suffix) or name in ("", ".", ".."):
        return None  # a file name or path, not a built-in name
    path = data_dir() / kind / f"{name}{suffix}"
    return path if is_file(path) else None


def resolve_builtin(
    kind: str,
    ref: str | Path,
    what: str,
    plural: str,
    suffix: str = ".toml",
    error: type[ParameterError] = ParameterError,
) -> tuple[Path, str]:
    """(path, label) of a file given by built-in name (``cstsim/data/<kind>``) or path.

    The label names the file in messages: ``<name><suffix>`` for a built-in one, the
    path as given otherwise. A reference that is neither raises ``error`` listing the
    built-in ``plural`` (``what``: the kind of file, for the message) with a suggestion.
    """
    ref_s = str(ref)
    path = builtin_path(kind, ref_s, suffix)
    if path is not None:
        return path, path.name
    path = Path(ref_s)
    if is_file(path):
        return path, str(path)
    names = builtin_names(kind, suffix)
    if names_a_file(ref_s, suffix):
        where = path.resolve()
        why = "is a directory" if where.is_dir() else "does not exist"
        raise error(
            f"{ref_s}: no such {what} file: {where} {why}; built-in {plural} are "
            f"{', '.join(names)}{suggest(path.stem, names)}"
        )
    raise error(
        f"{ref_s}: no such {what}; built-in {plural} are {', '.join(names)}"
        f"{suggest(ref_s, names)}, or give a path to a {suffix} file"
    )


# ---- results derived from files, kept while the files are unchanged ----------------

RACY_WINDOW_NS = 2_000_000_000  # a file changed this close to its reading is also hashed


def stamp(path: Path) -> tuple[int, int, int]:
    """What tells a changed file cheaply: modification time, size and inode."""
    st = path.stat()
    return st.st_mtime_ns, st.st_size, st.st_ino


def digest(path: Path) -> bytes:
    return hashlib.blake2b(path.read_bytes(), digest_size=16).digest()


class FileCache:
    """Values made from files (a parsed parameter set, scenario, table), each kept with
    the stamps of the files it was made from and given out again only while every one
    of those files is unchanged. Small and least-recently-used.

    A file's time stamp has a coarse grain on some file systems, so two writes of the
    same size in quick succession can leave it alone: a file written within
    :data:`RACY_WINDOW_NS` of its reading is compared by content as well (as git does
    with its "racily clean" entries)."""

    def __init__(self, size: int = 64):
        self.size = size
        self._entries: dict[object, tuple[object, list]] = {}

    def get(self, key: object) -> object | None:
        entry = self._entries.get(key)
        if entry is None:
            return None
        value, stamps = entry
        try:
            fresh = all(stamp(p) == s and (h is None or digest(p) == h) for p, s, h in stamps)
        except OSError:
            fresh = False
        if not fresh:
            del self._entries[key]
            return None
        self._entries[key] = self._entries.pop(key)  # most recently used
        return value

    def put(self, key: object, value: object, files: list[Path]) -> None:
        now = time.time_ns()
        try:
            stamps = []
            for p in files:
                s = stamp(p)
                racy = now - s[0] < RACY_WINDOW_NS
                stamps.append((p, s, digest(p) if racy else None))
        except OSError:
            return  # a file vanished: nothing to keep
        self._entries[key] = (value, stamps)
        while len(self._entries) > self.size:
            del self._entries[next(iter(self._entries))]

    def clear(self) -> None:
        self._entries.clear()


# ---- writing a run's outputs: all or nothing --------------------------------------

RUN_MANIFEST = "summary.json"  # the file that names every other file of a run


class OutputError(CstError, OSError):
    """An output directory that cannot be written as asked."""


class RunOutput:
    """The output directory of one run, written all at once or not at all.

    Every file goes into a fresh hidden folder beside ``directory``; :meth:`commit`
    writes the manifest (``summary.json``: a run id and the SHA-256 of every other file)
    last and then puts the folder in the place of ``directory``. So a run that is
    stopped (an error, Ctrl-C, SIGTERM) leaves the earlier outputs whole, a run that
    finishes leaves none of the earlier run's files behind, and no file is ever
    written through a symbolic link.

    An existing ``directory`` is replaced only if it is a run's output folder (it holds
    a manifest, and nothing the manifest does not name) or with ``overwrite``; anything
    else is refused, so that cstsim never deletes a folder of someone else's files."""

    def __init__(self, directory: str | Path, overwrite: bool = False):
        self.target = Path(directory)
        self.overwrite = overwrite
        self.run_id = uuid.uuid4().hex[:16]
        check_output_folder(self.target, overwrite)
        parent = self.target.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self.folder = Path(
                tempfile.mkdtemp(prefix=f".{self.target.name[:40]}.", suffix=".part", dir=parent)
            )
            os.chmod(self.folder, 0o777 & ~_umask())  # mkdtemp's folder is private
        except OSError as exc:
            raise OutputError(f"cannot write to {parent}: {exc.strerror or exc}") from None
        self.files: list[str] = []

    def path(self, name: str) -> Path:
        """Where to write the file ``name`` (a plain file name) of this run."""
        if Path(name).name != name or name in ("", ".", "..") or name == RUN_MANIFEST:
            raise ValueError(f"not a plain output file name: {name!r}")
        if name not in self.files:
            self.files.append(name)
        return self.folder / name

    def write_text(self, name: str, text: str) -> Path:
        p = self.path(name)
        p.write_text(text)
        return p

    def commit(self, summary: Mapping) -> list[Path]:
        """Write the manifest and put the run in place; the paths of its files."""
        manifest = dict(summary)
        manifest["run_id"] = self.run_id
        manifest["files"] = {name: file_sha256(self.folder / name) for name in self.files}
        write_json(self.folder / RUN_MANIFEST, manifest)
        old = None
        if self.target.exists():
            old = self.target.with_name(f".{self.target.name[:40]}.{self.run_id}.old")
            os.rename(self.target, old)
        os.rename(self.folder, self.target)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return [self.target / n for n in [*self.files, RUN_MANIFEST]]

    def discard(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)

    def __enter__(self) -> RunOutput:
        return self

    def __exit__(self, kind, exc, tb) -> None:
        if self.folder.exists():  # not committed
            self.discard()


def file_sha256(path: Path, block: int = 1 << 20) -> str:
    """The SHA-256 of a file, read a block at a time (a replay's derived.csv of a long log
    is hundreds of MB)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(block):
            digest.update(chunk)
    return digest.hexdigest()


def check_output_folder(target: Path, overwrite: bool = False) -> None:
    """Refuse an output folder :class:`RunOutput` would refuse: a symbolic link, a file, or
    (without ``overwrite``) a folder of files that are not a run's. Commands whose work
    takes long ask before they begin it, not only when they write."""
    t = Path(target)
    if t.is_symlink():
        raise OutputError(f"{t} is a symbolic link: give the real folder")
    if t.exists() and not t.is_dir():
        raise OutputError(f"{t} exists and is not a folder")
    if t.is_dir() and not overwrite:
        foreign = _foreign_files(t)
        if foreign:
            raise OutputError(
                f"{t} holds files that are not a cstsim run's ({', '.join(foreign[:3])}"
                f"{' ...' if len(foreign) > 3 else ''}): give an empty or new folder, or "
                "--overwrite to replace it"
            )


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _foreign_files(folder: Path) -> list[str]:
    """The entries of ``folder`` that its run manifest does not name (all of them if it
    has none); an empty folder has none."""
    names = sorted(p.name for p in folder.iterdir())
    if not names:
        return []
    manifest = folder / RUN_MANIFEST
    if manifest.is_symlink() or not manifest.is_file():
        return names
    try:
        listed = json.loads(manifest.read_text()).get("files", {})
    except (OSError, ValueError, AttributeError):
        return names
    if not isinstance(listed, Mapping):
        return names
    known = {*listed, RUN_MANIFEST}
    return [n for n in names if n not in known]


# ---- tables -------------------------------------------------------------------------

TABLE_FORMATS = ("csv", "xlsx", "parquet")


def column_header(name: str, unit: str) -> str:
    """``name [unit]``, ``[-]`` for a plain number: the header of a table column."""
    return f"{name} [{unit or '-'}]"


def write_table(
    path: Path, frame, fmt: str = "csv", decimal_comma: bool = False, run_id: str = ""
) -> Path:
    """Write a DataFrame whose ``attrs["units"]`` names the unit of each column.

    CSV and xlsx carry the units in the header (``name [unit]``); Parquet keeps the plain
    names and the units in its metadata. Numbers are written in full (they read back
    exactly). ``decimal_comma``: a CSV with ',' for the decimal point and ';' between
    fields, as a spreadsheet set to a European locale reads it. Returns the path written
    (with the format's suffix)."""
    if fmt not in TABLE_FORMATS:
        raise ValueError(f"format must be one of {', '.join(TABLE_FORMATS)} (got {fmt!r})")
    units = dict(frame.attrs.get("units", {}))
    path = path.with_suffix(f".{fmt}")
    if fmt == "parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pandas(frame, preserve_index=False)
        meta = {b"cstsim.units": json.dumps(units).encode(), b"cstsim.run_id": run_id.encode()}
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), **meta})
        pq.write_table(table, path)
        return path
    named = frame.rename(columns={c: column_header(c, units.get(c, "")) for c in frame.columns})
    if fmt == "xlsx":
        with _excel_writer(path) as writer:
            named.to_excel(writer, index=False, sheet_name="cstsim")
            writer.book.properties.identifier = run_id
        return path
    if decimal_comma:
        named.to_csv(path, index=False, sep=";", decimal=",")
    else:
        named.to_csv(path, index=False)
    return path


def _excel_writer(path: Path):
    try:
        import openpyxl  # noqa: F401
    except ImportError:
        raise CstError("writing .xlsx needs the openpyxl package: pip install openpyxl") from None
    import pandas as pd

    return pd.ExcelWriter(path, engine="openpyxl")


def read_table(path: str | Path):
    """A table cstsim wrote (CSV, xlsx or Parquet) as a DataFrame with the plain column
    names and ``attrs["units"]``; a CSV with decimal commas is recognised."""
    import pandas as pd

    path = Path(path)
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        frame = table.to_pandas()
        meta = (table.schema.metadata or {}).get(b"cstsim.units", b"{}")
        frame.attrs["units"] = json.loads(meta.decode())
        return frame
    if path.suffix == ".xlsx":
        frame = pd.read_excel(path, engine="openpyxl")
    else:
        with open(path) as fh:
            first = fh.readline()
        semicolons = ";" in first and "," not in first
        frame = pd.read_csv(
            path, sep=";" if semicolons else ",", decimal="," if semicolons else "."
        )
    units = {}
    names = []
    for col in frame.columns:
        name, _, unit = str(col).partition(" [")
        names.append(name)
        units[name] = "" if unit.rstrip("]") == "-" else unit.rstrip("]")
    frame.columns = names
    frame.attrs["units"] = units
    return frame

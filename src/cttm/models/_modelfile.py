"""The model-file container: named NumPy arrays plus one JSON header, with a checked digest.

A model file is a zip archive of `.npy` members (the layout of `numpy.savez_compressed`,
so `numpy.load(path, allow_pickle=False)` opens it too) with one extra member,
`__header__.npy`, holding a JSON object. The header lists every array's dtype and shape,
and its ``sha256`` field is the SHA-256 of the canonical JSON of the rest of the header
followed by every array (name, dtype, shape, bytes), so an edit to any array *or* to any
header value is detected. This module knows nothing of estimators (see
`cttm.models.persist`); docs/architecture.md describes the layering.

Reading bounds all it does before the digest is verified (the digest is checked last,
over everything; every value is checked by its reader whether or not it matches):

1. the archive's end records are read first: the directory they declare is bounded in
   entries (`MAX_MEMBERS`) and bytes (`MAX_DIRECTORY_BYTES`) before zipfile parses it;
   then the directory is read, and the declared sizes of all members together
   must stay under `max_bytes` before anything is decompressed (zip bombs);
2. the header (at most `MAX_HEADER_BYTES`, nesting at most `MAX_HEADER_DEPTH` deep) is
   parsed as strict JSON (no repeated key) and must be an object naming exactly the
   archive's members, each with a permitted dtype (bool, integers, floats, unicode
   strings — never objects, so no pickle) and a shape;
3. each array is decompressed only when a reader asks for it (`StoredArrays`, so that a
   reader may refuse an array from its declared dtype and shape, or never ask for one it
   does not know), with its size bounded by its declaration: its `.npy` header must agree
   with the JSON header's dtype and shape before the array is allocated, and its payload
   is read straight into it (no pickle is ever possible: only numeric, boolean and
   string dtypes pass);
4. the digest is recomputed over every array and compared (`StoredArrays.verify`).

Any failure is a `ModelFileError` that names the file and the reason. The digest is not a
signature: it detects accidental corruption and edits made without recomputing it, but
anyone who can write the file can also write a matching digest.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import math
import os
import struct
import zipfile
import zlib
from collections import Counter
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from cttm.exceptions import ModelFileError

__all__ = [
    "HEADER_MEMBER",
    "MAX_BYTES",
    "MAX_HEADER_BYTES",
    "StoredArrays",
    "canonical_json",
    "digest",
    "open_container",
    "read_container",
    "write_container",
]

HEADER_MEMBER = "__header__"
# Bounds on what a model file may make the loader read. The largest model of the project
# (CTTM with m = 10 networks, paper defaults) holds about 2 MB of arrays.
MAX_BYTES = 512 * 2**20
MAX_HEADER_BYTES = 16 * 2**20
# Lists and objects within each other in the header: cttm writes fewer than 10 levels; the
# bound keeps every recursive walk of the header (decoding, checks, the digest's JSON) far
# from Python's recursion limit.
MAX_HEADER_DEPTH = 64
MAX_MEMBERS = 100_000
# The central directory zipfile reads and parses whole on opening: 46 bytes per entry plus
# its name and extra fields; a few hundred bytes per member is ample for cttm's names.
MAX_DIRECTORY_BYTES = 32 * 2**20
_ALLOWED_KINDS = "biufU"  # bool, int, uint, float, unicode: never object ("O") or void
_PICKLE_MAGIC = (b"\x80", b"(", b"c")  # protocol 2+ opcode, protocol 0 MARK / GLOBAL


def canonical_json(value: Any) -> bytes:
    """One byte string per JSON value: sorted keys, no spaces, ASCII, no NaN."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      allow_nan=False).encode("ascii")


def digest(header: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> str:
    """SHA-256 over the header (without its ``sha256`` field) and every array."""
    h = hashlib.sha256()
    h.update(b"cttm-model-digest\0")
    body = canonical_json({k: v for k, v in header.items() if k != "sha256"})
    h.update(len(body).to_bytes(8, "little"))
    h.update(body)
    for name in sorted(arrays):
        arr = np.ascontiguousarray(arrays[name])
        meta = canonical_json([name, arr.dtype.str, list(arr.shape)])
        h.update(len(meta).to_bytes(8, "little"))
        h.update(meta)
        payload = arr.reshape(-1).view(np.uint8)  # the bytes of tobytes(), not copied
        h.update(payload.size.to_bytes(8, "little"))
        h.update(payload)
    return h.hexdigest()


def _normalised(arrays: Mapping[str, Any]) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for name, value in arrays.items():
        if not isinstance(name, str) or not name or name == HEADER_MEMBER or "\\" in name \
                or name.startswith("/") or ".." in name.split("/"):
            raise ModelFileError(f"Cannot store an array named {name!r} in a model file.")
        arr = np.asarray(value)
        if arr.dtype.kind not in _ALLOWED_KINDS:
            raise ModelFileError(
                f"Cannot store array {name!r} of dtype {arr.dtype} in a model file; only "
                "numbers, booleans and strings are stored (no objects, no pickle).")
        out[name] = np.ascontiguousarray(arr.astype(arr.dtype.newbyteorder("<")))
    return out


def _npy_bytes(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, arr, allow_pickle=False)
    return buf.getvalue()


def write_container(path: str | Path, header: Mapping[str, Any],
                    arrays: Mapping[str, Any]) -> tuple[Path, str, dict[str, Any]]:
    """Write `arrays` and `header` (a JSON object) to `path`; return (path, sha256, header).

    The header written is `header` plus ``arrays`` (each array's dtype and shape) and
    ``sha256``. The file is written to a temporary name and renamed, so a failed write
    never leaves a half-written model under `path`.
    """
    stored = _normalised(arrays)
    full = dict(header)
    full.pop("sha256", None)
    full["arrays"] = {name: {"dtype": arr.dtype.str, "shape": list(arr.shape)}
                      for name, arr in sorted(stored.items())}
    try:
        canonical_json(full)
    except (TypeError, ValueError) as exc:
        raise ModelFileError(f"The model header is not JSON-serialisable: {exc}.") from None
    full["sha256"] = digest(full, stored)
    text = json.dumps(full, indent=1, sort_keys=True, allow_nan=False)
    path = Path(path)
    if path.is_dir():
        raise ModelFileError(f"{path} is a folder; give a model file name such as "
                             f"{path / 'model.cttm.npz'}.")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            zf.writestr(f"{HEADER_MEMBER}.npy", _npy_bytes(np.array(text)))
            for name in sorted(stored):
                zf.writestr(f"{name}.npy", _npy_bytes(stored[name]))
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path, full["sha256"], full


# -- reading --------------------------------------------------------------------------------
def _refuse(path: Path, reason: str) -> ModelFileError:
    return ModelFileError(f"{path}: {reason}")


def _sniff(path: Path) -> str:
    with path.open("rb") as fh:
        head = fh.read(8)
    if head.startswith(b"\x93NUMPY"):
        return "it is a single .npy array, not a cttm model archive"
    if head[:1] in _PICKLE_MAGIC:
        return ("it looks like a Python pickle; cttm model files never hold pickles, and "
                "pickles are never loaded")
    if not head:
        return "the file is empty"
    return "it is not a zip archive (a cttm model file is a .npz zip archive)"


# The end records of a zip archive (APPNOTE.TXT 4.3.14-4.3.16), as zipfile reads them.
_END = struct.Struct("<4s4H2LH")
_END_SIGNATURE = b"PK\x05\x06"
_END64_LOCATOR = struct.Struct("<4sLQL")
_END64 = struct.Struct("<4sQ2H2L4Q")


def _declared_directory(fh: Any, file_size: int) -> tuple[int, int]:
    """(entries, bytes) of the central directory, as the archive's end records declare them.

    Read from the end records alone, before zipfile parses the directory (which it does
    whole, whatever its size). Where the records could be read in more than one way (a
    zip64 record before its locator, or where the locator points), the largest reading
    counts, so this bound holds for whichever reading zipfile takes.
    """
    tail_size = min(file_size, _END.size + 0xFFFF)  # the record plus the longest comment
    fh.seek(file_size - tail_size)
    tail = fh.read(tail_size)
    if tail[-_END.size:-_END.size + 4] == _END_SIGNATURE:
        at = len(tail) - _END.size
    else:
        at = tail.rfind(_END_SIGNATURE)
    if at < 0 or len(tail) - at < _END.size:
        return 0, 0  # no end record: zipfile refuses the file without parsing anything
    fields = _END.unpack_from(tail, at)
    entries, size = max(fields[3], fields[4]), fields[5]
    locator_at = file_size - tail_size + at - _END64_LOCATOR.size
    if locator_at < 0:
        return entries, size
    fh.seek(locator_at)
    locator = fh.read(_END64_LOCATOR.size)
    if len(locator) != _END64_LOCATOR.size or locator[:4] != b"PK\x06\x07":
        return entries, size
    readings = []  # a zip64 record replaces the end record's values (then placeholders)
    for record_at in (locator_at - _END64.size, _END64_LOCATOR.unpack(locator)[2]):
        if not 0 <= record_at <= file_size - _END64.size:
            continue
        fh.seek(record_at)
        record = _END64.unpack(fh.read(_END64.size))
        if record[0] == b"PK\x06\x06":
            readings.append((max(record[6], record[7]), record[8]))
    if not readings:
        return entries, size
    return max(r[0] for r in readings), max(r[1] for r in readings)


def _check_directory(path: Path) -> None:
    """Refuse an archive whose directory is larger than a model file can need."""
    with path.open("rb") as fh:
        entries, size = _declared_directory(fh, path.stat().st_size)
    if entries > MAX_MEMBERS:
        raise _refuse(path, f"the archive declares {entries} members, more than "
                            f"{MAX_MEMBERS}; refused before reading its directory.")
    if size > MAX_DIRECTORY_BYTES:
        raise _refuse(path, f"the archive's directory declares {size} bytes, more than "
                            f"{MAX_DIRECTORY_BYTES}; refused before reading it.")


def _strict_object(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """A JSON object from its (key, value) pairs, refusing a repeated key; linear time."""
    out = dict(pairs)
    if len(out) != len(pairs):
        dupes = sorted(k for k, n in Counter(k for k, _ in pairs).items() if n > 1)
        raise ValueError(f"duplicate key(s) {dupes[:5]}")
    return out


def _depth_exceeds(value: Any, limit: int) -> bool:
    """Whether lists and dicts nest more than `limit` deep in `value` (no recursion)."""
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict | list):
            if depth > limit:
                return True
            children = item.values() if isinstance(item, dict) else item
            stack.extend((child, depth + 1) for child in children
                         if isinstance(child, dict | list))
    return False


def _no_constant(name: str) -> Any:
    raise ValueError(f"non-standard JSON constant {name}")


def _read_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo, limit: int) -> bytes:
    """The member's bytes, never more than min(declared size, limit)."""
    if info.file_size > limit:
        raise ValueError(f"declares {info.file_size} bytes, more than the {limit} allowed")
    with zf.open(info) as fh:
        data = fh.read(info.file_size + 1)
    if len(data) != info.file_size:
        raise ValueError(f"holds {len(data)} bytes, not the {info.file_size} it declares")
    return data


def _parse_npy(data: bytes, what: str) -> np.ndarray:
    """Parse one .npy payload held in memory (the header member), its header checked first."""
    buf = io.BytesIO(data)
    try:
        version = np.lib.format.read_magic(buf)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(buf)
        elif version in ((2, 0), (3, 0)):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(buf)
        else:
            raise ValueError(f"unknown .npy version {version}")
    except (ValueError, SyntaxError, TypeError, EOFError) as exc:
        raise ValueError(f"{what} is not a valid .npy member ({exc})") from None
    if dtype.kind not in _ALLOWED_KINDS:
        raise ValueError(f"{what} has dtype {dtype}; model files hold only numbers, booleans "
                         "and strings (an object array would need pickle, which is never "
                         "loaded)")
    if fortran:
        raise ValueError(f"{what} is stored in Fortran order; cttm writes C order")
    payload = math.prod(shape) * dtype.itemsize
    if len(data) - buf.tell() != payload:
        raise ValueError(f"{what} holds {len(data) - buf.tell()} data bytes where its shape "
                         f"needs {payload}")
    buf.seek(0)
    return np.lib.format.read_array(buf, allow_pickle=False)


def _expected_arrays(spec: Any) -> dict[str, tuple[np.dtype, tuple[int, ...]]]:
    if not isinstance(spec, dict):
        raise ValueError("the header's 'arrays' entry is not an object")
    out: dict[str, tuple[np.dtype, tuple[int, ...]]] = {}
    for name, entry in spec.items():
        if not isinstance(entry, dict) or set(entry) != {"dtype", "shape"}:
            raise ValueError(f"the header's entry for array {name!r} is not "
                             "{'dtype': ..., 'shape': [...]}")
        dtype_text, shape = entry["dtype"], entry["shape"]
        if not isinstance(dtype_text, str) or not isinstance(shape, list) or not all(
                isinstance(n, int) and not isinstance(n, bool) and 0 <= n for n in shape):
            raise ValueError(f"the header's dtype or shape of array {name!r} is malformed")
        try:
            dtype = np.dtype(dtype_text)
        except TypeError:
            raise ValueError(f"the header names an unknown dtype {dtype_text!r} for array "
                             f"{name!r}") from None
        if dtype.kind not in _ALLOWED_KINDS or dtype.str != dtype_text:
            raise ValueError(f"the header gives array {name!r} the dtype {dtype_text!r}; only "
                             "little-endian numbers, booleans and strings are allowed")
        out[name] = (dtype, tuple(shape))
    return out


class StoredArrays(Mapping[str, np.ndarray]):
    """The arrays of an open model file, each read when first asked for.

    Names, dtypes and shapes come from the file's header (checked against the archive);
    `declared` gives them without decompressing anything, so a reader may refuse a member
    from its declaration alone. An array is decompressed (into an array of its declared
    size, never more) and parsed only when looked up; `unread` names those never looked
    up, and `verify` compares the digest over all of them.
    """

    def __init__(self, path: Path, zf: zipfile.ZipFile, header: dict[str, Any],
                 members: dict[str, zipfile.ZipInfo],
                 expected: dict[str, tuple[np.dtype, tuple[int, ...]]]) -> None:
        self._path, self._zf, self._header = path, zf, header
        self._members, self._expected = members, expected
        self._read: dict[str, np.ndarray] = {}

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._expected:
            raise KeyError(name)
        if name not in self._read:
            self._read[name] = self._load(name)
        return self._read[name]

    def __contains__(self, name: object) -> bool:  # Mapping's would read the array
        return name in self._expected

    def __iter__(self) -> Iterator[str]:
        return iter(sorted(self._expected))

    def __len__(self) -> int:
        return len(self._expected)

    def declared(self, name: str) -> tuple[np.dtype, tuple[int, ...]]:
        """The dtype and shape the header declares for array `name` (nothing is read)."""
        return self._expected[name]

    def unread(self) -> list[str]:
        """The arrays never looked up, sorted."""
        return sorted(set(self._expected) - set(self._read))

    def verify(self) -> str:
        """Read what was not read yet and check the digest; return it (ModelFileError)."""
        actual = digest(self._header, {name: self[name] for name in self._expected})
        if actual != self._header["sha256"]:
            raise _refuse(self._path, "the header or the arrays do not match the file's "
                                      "SHA-256 digest; the file was altered or corrupted, so "
                                      "it is refused.")
        return actual

    def _load(self, name: str) -> np.ndarray:
        try:
            with self._zf.open(self._members[name]) as fh:
                return _read_npy(fh, self._members[name].file_size, f"array {name!r}",
                                 self._expected[name])
        except (ValueError, zipfile.BadZipFile, zlib.error, EOFError, OSError,
                NotImplementedError, RuntimeError, OverflowError, MemoryError) as exc:
            raise _refuse(self._path, f"array {name!r} cannot be read ({exc}); the file is "
                                      "corrupt or was edited.") from None


class _CountingReader:
    """A file's `read`, counting the bytes it returned (the .npy header's length)."""

    def __init__(self, fh: Any) -> None:
        self.fh, self.count = fh, 0

    def read(self, size: int = -1) -> bytes:
        data = self.fh.read(size)
        self.count += len(data)
        return data


_READ_CHUNK = 2**20


def _read_npy(fh: Any, size: int, what: str, expected: tuple[np.dtype, tuple[int, ...]]
              ) -> np.ndarray:
    """One .npy member of `size` bytes, its header checked before its array is allocated.

    The payload is read straight into the array in chunks, so reading costs the array's
    declared size and no copy of it.
    """
    counted = _CountingReader(fh)
    try:
        version = np.lib.format.read_magic(counted)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(counted)
        elif version in ((2, 0), (3, 0)):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(counted)
        else:
            raise ValueError(f"unknown .npy version {version}")
    except (ValueError, SyntaxError, TypeError, EOFError) as exc:
        raise ValueError(f"{what} is not a valid .npy member ({exc})") from None
    want_dtype, want_shape = expected
    if dtype != want_dtype or tuple(shape) != want_shape or fortran:
        raise ValueError(f"{what} is {dtype.str} {tuple(shape)}"
                         f"{' in Fortran order' if fortran else ''} but the header says "
                         f"{want_dtype.str} {want_shape}")
    payload = math.prod(shape) * dtype.itemsize
    if size - counted.count != payload:
        raise ValueError(f"{what} holds {size - counted.count} data bytes where its shape "
                         f"needs {payload}")
    arr = np.empty(shape, dtype=dtype)
    flat = arr.reshape(-1).view(np.uint8)
    done = 0
    while done < flat.size:
        n = fh.readinto(flat[done:done + _READ_CHUNK])
        if not n:
            break
        done += n
    if done != flat.size or fh.read(1):
        raise ValueError(f"{what} holds {done} data bytes, not the {payload} it declares")
    return arr


@contextlib.contextmanager
def open_container(path: str | Path, *, max_bytes: int = MAX_BYTES,
                   check_header: Callable[[dict[str, Any]], None] | None = None,
                   ) -> Iterator[tuple[dict[str, Any], StoredArrays]]:
    """Open a model file: (header, arrays) with the header checked and no array read yet.

    Steps 1 and 2 of the module docstring run on entering; each array is read (step 3)
    when looked up, and ``arrays.verify()`` (step 4) returns the digest once the caller
    has what it needs. `check_header(header)`, when given, runs on the parsed header
    before anything else is read (e.g. the format version check); it raises
    ModelFileError to refuse the file.
    """
    path = Path(path)
    if not path.exists():
        raise _refuse(path, "no such model file.")
    if not path.is_file():
        raise _refuse(path, "not a file; give the path of a model file (*.cttm.npz).")
    try:
        if path.stat().st_size > max_bytes:
            raise _refuse(path, f"the file is {path.stat().st_size} bytes, more than the "
                                f"{max_bytes} a model file may have.")
        if not zipfile.is_zipfile(path):
            raise _refuse(path, f"not a cttm model file: {_sniff(path)}.")
        _check_directory(path)
        zf = zipfile.ZipFile(path)
        try:
            opened = _open_archive(path, zf, max_bytes, check_header)
        except BaseException:
            zf.close()
            raise
    except ModelFileError:
        raise
    except PermissionError:
        raise _refuse(path, "permission denied.") from None
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError, ValueError, KeyError,
            NotImplementedError, RuntimeError, OverflowError, MemoryError) as exc:
        # The archive itself is damaged (directory, local headers, compressed streams).
        raise _refuse(path, f"the file is corrupt or not a cttm model file ({exc}).") from None
    with zf:
        yield opened


def read_container(path: str | Path, *, max_bytes: int = MAX_BYTES,
                   check_header: Callable[[dict[str, Any]], None] | None = None,
                   ) -> tuple[dict[str, Any], dict[str, np.ndarray], str]:
    """Read and verify a whole model file: (header, arrays, sha256); see `open_container`."""
    with open_container(path, max_bytes=max_bytes, check_header=check_header) as (
            header, arrays):
        sha = arrays.verify()
        return header, dict(arrays), sha


def _open_archive(path: Path, zf: zipfile.ZipFile, max_bytes: int,
                  check_header: Callable[[dict[str, Any]], None] | None
                  ) -> tuple[dict[str, Any], StoredArrays]:
    infos = zf.infolist()
    if len(infos) > MAX_MEMBERS:
        raise _refuse(path, f"the archive has {len(infos)} members, more than {MAX_MEMBERS}.")
    members: dict[str, zipfile.ZipInfo] = {}
    for info in infos:
        name = info.filename
        if not name.endswith(".npy") or info.is_dir():
            raise _refuse(path, f"unexpected archive member {name!r}; a model file holds only "
                                ".npy arrays.")
        if info.flag_bits & 0x1:
            raise _refuse(path, f"archive member {name!r} is encrypted.")
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise _refuse(path, f"archive member {name!r} uses an unsupported compression.")
        key = name[: -len(".npy")]
        if key in members:
            raise _refuse(path, f"archive member {name!r} appears twice.")
        members[key] = info
    total = sum(info.file_size for info in infos)
    if total > max_bytes:
        raise _refuse(path, f"its members would decompress to {total} bytes, more than the "
                            f"{max_bytes} allowed; refused before decompressing (a zip bomb "
                            "or not a cttm model).")
    if HEADER_MEMBER not in members:
        raise _refuse(path, "no header; not a cttm model file.")
    try:
        raw = _read_member(zf, members[HEADER_MEMBER], MAX_HEADER_BYTES)
        text_arr = _parse_npy(raw, "the header member")
    except ValueError as exc:
        raise _refuse(path, f"the header cannot be read ({exc}); the file is corrupt.") \
            from None
    if text_arr.dtype.kind != "U" or text_arr.shape != ():
        raise _refuse(path, "the header is not one text value; the file is corrupt.")
    too_deep = _refuse(path, f"the header nests lists or objects more than "
                             f"{MAX_HEADER_DEPTH} deep; not a cttm model file.")
    try:
        header = json.loads(str(text_arr), object_pairs_hook=_strict_object,
                            parse_constant=_no_constant)
    except RecursionError:
        raise too_deep from None
    except (json.JSONDecodeError, ValueError) as exc:
        raise _refuse(path, f"the header is not valid JSON ({exc}); the file is corrupt.") \
            from None
    if _depth_exceeds(header, MAX_HEADER_DEPTH):
        raise too_deep
    if not isinstance(header, dict):
        raise _refuse(path, f"the header is a JSON {type(header).__name__}, not an object; "
                            "not a cttm model file.")
    if check_header is not None:
        check_header(header)
    if not isinstance(header.get("sha256"), str):
        raise _refuse(path, "the header has no 'sha256' digest; the file is incomplete.")
    try:
        expected = _expected_arrays(header.get("arrays"))
    except ValueError as exc:
        raise _refuse(path, f"{exc}; the file is corrupt or was edited.") from None
    names = set(members) - {HEADER_MEMBER}
    if names != set(expected):
        missing = sorted(set(expected) - names)
        unlisted = sorted(names - set(expected))
        raise _refuse(path, "the archive's arrays do not match its header (missing "
                            f"{missing[:5]}, not listed {unlisted[:5]}); the file is corrupt "
                            "or was edited.")
    claimed = sum(math.prod(shape) * dt.itemsize for dt, shape in expected.values())
    if claimed > max_bytes:
        raise _refuse(path, f"its header declares {claimed} bytes of arrays, more than the "
                            f"{max_bytes} allowed.")
    return header, StoredArrays(path, zf, header, members, expected)

"""Reading the files a user hands over: sizes checked before memory is allocated, every field checked.

One reader per kind of file, shared by the core and the simulator, each raising
:class:`~mccb.exceptions.InvalidInputError` (or the ``error`` type given) with a message
that names the file, the field and what is allowed -- never numpy's or json's own:

* :func:`read_json` -- a JSON file of at most ``max_bytes`` and ``max_depth`` levels of
  nesting (checked before parsing, so ``[[[[...`` is no ``RecursionError``), UTF-8, UTF-16
  or UTF-32 (as JSON allows), no ``NaN``/``Infinity``;
* :class:`Fields` and the ``*_field`` checks -- one field of a JSON object (or any mapping):
  its type, length, finiteness and range (``"arm_joints": "joint1"`` is "must be a list of
  names, got a string", not six joints);
* :func:`read_npy` -- a ``.npy`` array whose header is checked against the file's size
  and the memory budget before its data is read; real numbers only (no complex, no objects);
* :class:`NpzArchive` -- an ``.npz`` archive whose entries are checked against the names
  the format allows (an unknown entry is refused unread) and whose headers are checked
  against the sizes the zip directory states, before anything is inflated;
* :func:`describe_file` -- what a file is by its first bytes ("a MATLAB .mat file"), for
  a message when the wrong kind of file was given.

>>> import json, pathlib, tempfile
>>> p = pathlib.Path(tempfile.mkdtemp()) / "limits.json"
>>> _ = p.write_text(json.dumps({"max_speed": -1.0}))
>>> Fields(read_json(p, "--limits"), f"--limits {p.name}").number("max_speed", minimum=0.0)
Traceback (most recent call last):
...
mccb.exceptions.InvalidInputError: --limits limits.json: field 'max_speed' must be at least 0.0, got -1.0
"""

from __future__ import annotations

import json
import math
import numbers
import os
import re
import zipfile
import zlib
from pathlib import Path
from typing import Any, Callable, Collection, Mapping, Sequence

import numpy as np

from mccb.exceptions import InvalidInputError
from mccb.output import check_input_file

__all__ = ["MAX_JSON_BYTES", "MAX_JSON_DEPTH", "MAX_ARRAY_BYTES", "read_json", "json_depth", "Fields",
           "number_field", "numbers_field", "string_field", "strings_field", "bool_field", "read_npy",
           "NpzArchive", "describe_file", "check_real_array"]

#: Largest JSON file read (a targets file, a robot adapter, a limits file are a few KiB).
MAX_JSON_BYTES = 4 * 1024 * 1024
#: Deepest nesting of lists and objects in a JSON file.
MAX_JSON_DEPTH = 32
#: Largest array read from a user's ``.npy`` or ``.npz`` file (a 100,000-node trajectory is 2.4 MB).
MAX_ARRAY_BYTES = 1024 * 1024 * 1024
_MAX_HEADER = 64 * 1024  # a .npy header's largest size: numpy's own limit is 10 KiB
_MISSING = object()
#: What reading a damaged zip archive raises (a bad CRC, a cut deflate stream, an unknown method, ...).
_ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, OSError, EOFError, NotImplementedError, RuntimeError)


# --------------------------------------------------------------------------- what a file is
_MAGIC = ((b"PK\x03\x04", "a zip archive (such as an .npz)"), (b"PK\x05\x06", "an empty zip archive"),
          (b"\x93NUMPY", "a NumPy .npy array"), (b"MATLAB", "a MATLAB .mat file"),
          (b"\x89HDF\r\n\x1a\n", "an HDF5 file (such as a MATLAB v7.3 .mat file)"),
          (b"\x89PNG", "a PNG image"), (b"%PDF", "a PDF document"))


def describe_file(path: str | os.PathLike) -> str:
    """What ``path`` is, from its first bytes: ``"a MATLAB .mat file"``, ``"a text file"``, ..."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(512)
    except OSError as exc:
        return f"unreadable ({exc.strerror or exc})"
    if not head:
        return "an empty file"
    for magic, what in _MAGIC:
        if head.startswith(magic):
            return what
    if head[4:8] == b"ftyp":
        return "an MP4 video"
    try:
        head.decode("utf-8")
        return "a text file"
    except UnicodeDecodeError as exc:
        return "a text file" if exc.start > len(head) - 4 else "a binary file of an unknown kind"


# --------------------------------------------------------------------------- JSON
def json_depth(text: str) -> int:
    """The deepest nesting of ``[`` and ``{`` in JSON ``text`` (strings skipped), without parsing it."""
    stripped = re.sub(r'"(?:[^"\\]|\\.)*"', '""', text)
    depth = deepest = 0
    for ch in stripped:
        if ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    return deepest


def _decode(data: bytes, where: str, error: type[Exception]) -> str:
    encoding = json.detect_encoding(data)
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        raise error(f"{where} is not {encoding.upper()} text (a byte that is no character at offset "
                    f"{exc.start}); save it as UTF-8") from None


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def read_json(path: str | os.PathLike, option: str, *, max_bytes: int = MAX_JSON_BYTES,
              max_depth: int = MAX_JSON_DEPTH, error: type[Exception] = InvalidInputError) -> Any:
    """The value of a JSON file, its size and nesting checked before it is parsed.

    Args:
        path: The file.
        option: What named it, for messages (``"--targets"``, ``"--robot"``).
        max_bytes, max_depth: The largest file and the deepest nesting accepted.
        error: The exception type raised (an :class:`InvalidInputError`).

    Raises:
        error: not a file, too large, nested too deep, not text, not JSON, or a NaN/Infinity
            (which JSON does not allow); the message names the file, the line and the column.
    """
    try:
        p = check_input_file(path, option, max_bytes=max_bytes)
    except InvalidInputError as exc:
        raise error(str(exc)) from None
    where = f"{option} {path}"
    with open(p, "rb") as fh:
        data = fh.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise error(f"{where} is larger than such a file may be ({max_bytes} bytes)")
    text = _decode(data, where, error)
    if text.startswith("\ufeff"):
        text = text[1:]
    depth = json_depth(text)
    if depth > max_depth:
        raise error(f"{where} nests lists or objects {depth} levels deep, more than the {max_depth} such a file "
                    "may have")
    try:
        return json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise error(f"{where} is not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})") from None
    except ValueError as exc:  # NaN, Infinity
        raise error(f"{where} is not valid JSON: {exc}; write a number (or null where the field allows it)") \
            from None
    except RecursionError:  # pragma: no cover - the depth check comes first
        raise error(f"{where} nests too deep") from None


# --------------------------------------------------------------------------- fields
def _real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _range_problem(v: float, minimum: float | None, maximum: float | None, above: float | None) -> str | None:
    if minimum is not None and v < minimum:
        return f"must be at least {minimum}"
    if above is not None and v <= above:
        return f"must be greater than {above}"
    if maximum is not None and v > maximum:
        return f"must be at most {maximum}"
    return None


def number_field(value: Any, field: str, source: str, *, minimum: float | None = None,
                 maximum: float | None = None, above: float | None = None, integer: bool = False,
                 error: type[Exception] = InvalidInputError) -> float:
    """``value`` as a float (an int with ``integer``): a finite real number in the range.

    ``source`` names the file (``"--robot arm.json"``), ``field`` the field (``"tcp_offset"``).
    """
    what = "an integer" if integer else "a finite number"
    if not _real(value) or not math.isfinite(float(value)):
        raise error(f"{source}: field {field!r} must be {what}, got {_shown(value)}")
    if integer and not float(value).is_integer():
        raise error(f"{source}: field {field!r} must be {what}, got {_shown(value)}")
    problem = _range_problem(float(value), minimum, maximum, above)
    if problem:
        raise error(f"{source}: field {field!r} {problem}, got {_shown(value)}")
    return int(value) if integer else float(value)


def numbers_field(value: Any, field: str, source: str, *, length: int | None = None, min_length: int = 1,
                  minimum: float | None = None, maximum: float | None = None, above: float | None = None,
                  null: float | None = None, error: type[Exception] = InvalidInputError) -> list[float]:
    """``value`` as a list of floats: a list (or tuple) of ``length`` finite real numbers in the range.

    With ``null`` given, a JSON ``null`` entry stands for that value (e.g. ``-inf``: unbounded).
    """
    size = f"{length}" if length is not None else f"at least {min_length}"
    kind = "numbers" + (" or null" if null is not None else "")
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
        raise error(f"{source}: field {field!r} must be a list of {size} {kind}, got {_shown(value)}")
    if (length is not None and len(value) != length) or len(value) < min_length:
        raise error(f"{source}: field {field!r} must be a list of {size} {kind}, got {len(value)}: {_shown(value)}")
    out = []
    for i, v in enumerate(value):
        if v is None and null is not None:
            out.append(null)
            continue
        out.append(number_field(v, f"{field}[{i}]", source, minimum=minimum, maximum=maximum, above=above,
                                error=error))
    return out


def string_field(value: Any, field: str, source: str, *, choices: Collection[str] | None = None,
                 max_length: int = 1000, error: type[Exception] = InvalidInputError) -> str:
    """``value`` as a non-empty string (one of ``choices`` if given)."""
    if not isinstance(value, str) or not value or len(value) > max_length:
        raise error(f"{source}: field {field!r} must be a non-empty string, got {_shown(value)}")
    if choices is not None and value not in choices:
        raise error(f"{source}: field {field!r} must be one of {', '.join(map(str, choices))}, got {_shown(value)}")
    return value


def strings_field(value: Any, field: str, source: str, *, length: int | None = None, min_length: int = 1,
                  unique: bool = True, error: type[Exception] = InvalidInputError) -> list[str]:
    """``value`` as a list of non-empty strings (``length`` of them; distinct with ``unique``).

    A single string is refused, not read as a list of its characters.
    """
    size = f"{length}" if length is not None else f"at least {min_length}"
    if isinstance(value, str) or not isinstance(value, (list, tuple)):
        raise error(f"{source}: field {field!r} must be a list of {size} names, got {_shown(value)}"
                    + (" (a string, not a list)" if isinstance(value, str) else ""))
    if (length is not None and len(value) != length) or len(value) < min_length:
        raise error(f"{source}: field {field!r} must be a list of {size} names, got {len(value)}: {_shown(value)}")
    out = [string_field(v, f"{field}[{i}]", source, error=error) for i, v in enumerate(value)]
    if unique and len(set(out)) != len(out):
        twice = sorted({v for v in out if out.count(v) > 1})
        raise error(f"{source}: field {field!r} names {', '.join(twice)} twice")
    return out


def bool_field(value: Any, field: str, source: str, error: type[Exception] = InvalidInputError) -> bool:
    """``value`` if it is ``true`` or ``false``."""
    if not isinstance(value, bool):
        raise error(f"{source}: field {field!r} must be true or false, got {_shown(value)}")
    return value


class Fields:
    """The fields of one JSON object from a file, each read with its check; messages name file and field.

    Args:
        data: The object (a ``dict``).
        source: What the messages call the file (``"--limits lim.json"``).
        what: What the object is, if it is not a dict (``"a limits object"``).
        error: The exception type raised.
    """

    def __init__(self, data: Any, source: str, what: str = "a JSON object",
                 error: type[Exception] = InvalidInputError) -> None:
        if not isinstance(data, Mapping):
            raise error(f"{source} must hold {what} ({{\"field\": value, ...}}), got {type(data).__name__}")
        self.data, self.source, self.error = data, source, error

    def __contains__(self, key: str) -> bool:
        return key in self.data

    def _get(self, key: str, default: Any) -> Any:
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            raise self.error(f"{self.source}: field {key!r} is missing")
        return default

    def unknown(self, allowed: Collection[str]) -> None:
        """Refuse fields other than ``allowed`` (a misspelt field would otherwise be ignored)."""
        extra = sorted(k for k in self.data if k not in allowed)
        if extra:
            raise self.error(f"{self.source}: unknown field(s) {', '.join(map(repr, extra))}; the fields are "
                             f"{', '.join(sorted(allowed))}")

    def number(self, key: str, default: Any = _MISSING, **checks: Any) -> Any:
        value = self._get(key, default)
        return value if key not in self.data else number_field(value, key, self.source, error=self.error, **checks)

    def numbers(self, key: str, default: Any = _MISSING, **checks: Any) -> Any:
        value = self._get(key, default)
        return value if key not in self.data else numbers_field(value, key, self.source, error=self.error, **checks)

    def string(self, key: str, default: Any = _MISSING, **checks: Any) -> Any:
        value = self._get(key, default)
        return value if key not in self.data else string_field(value, key, self.source, error=self.error, **checks)

    def strings(self, key: str, default: Any = _MISSING, **checks: Any) -> Any:
        value = self._get(key, default)
        return value if key not in self.data else strings_field(value, key, self.source, error=self.error,
                                                                **checks)

    def boolean(self, key: str, default: Any = _MISSING) -> Any:
        value = self._get(key, default)
        return value if key not in self.data else bool_field(value, key, self.source, error=self.error)


# --------------------------------------------------------------------------- arrays
def check_real_array(a: np.ndarray, where: str, error: type[Exception] = InvalidInputError) -> None:
    """Refuse an array that is not of real numbers: complex (its imaginary part would be dropped),
    objects (pickles), strings, booleans."""
    kind = a.dtype.kind
    if kind == "c":
        raise error(f"{where} holds complex numbers; mccb takes real numbers only (the imaginary part would be "
                    "lost)")
    if kind not in "iuf":
        what = {"O": "Python objects", "U": "text", "S": "bytes", "b": "booleans", "V": "records"}.get(kind, str(a.dtype))
        raise error(f"{where} holds {what} (dtype {a.dtype}), not real numbers")


def _header(fh, where: str, error: type[Exception]) -> tuple[tuple[int, ...], bool, np.dtype]:
    """A ``.npy`` stream's header, checked: (shape, fortran order, dtype)."""
    fmt = np.lib.format
    try:
        version = fmt.read_magic(fh)
        if version == (1, 0):
            return fmt.read_array_header_1_0(fh, max_header_size=_MAX_HEADER)
        if version in ((2, 0), (3, 0)):
            return fmt.read_array_header_2_0(fh, max_header_size=_MAX_HEADER)
    except Exception as exc:  # numpy parses the header with ast and tokenize: any of their errors
        raise error(f"{where} is not a readable NumPy array ({type(exc).__name__}: {exc})") from None
    raise error(f"{where} is a NumPy array of format version {version}, which this mccb does not read")


def _nbytes(shape: tuple[int, ...], dtype: np.dtype) -> int:
    return math.prod(int(s) for s in shape) * dtype.itemsize


def read_npy(path: str | os.PathLike, option: str, *, ndim: int | None = None, max_bytes: int = MAX_ARRAY_BYTES,
             finite: bool = True, error: type[Exception] = InvalidInputError) -> np.ndarray:
    """A float array from a ``.npy`` file, its header checked against the file before the data is read.

    Raises:
        error: not a ``.npy`` file (the message says what it is instead), a header whose shape does
            not fit the file's size (truncated or forged), larger than ``max_bytes``, not real
            numbers (complex, objects, text), not ``ndim``-dimensional, or not finite (the message
            names the first non-finite entry, counting from 1).
    """
    try:
        p = check_input_file(path, option)
    except InvalidInputError as exc:
        raise error(str(exc)) from None
    where = f"{option} {path}"
    with open(p, "rb") as fh:
        if fh.read(6) != b"\x93NUMPY":
            raise error(f"{where} is not a NumPy .npy file: it is {describe_file(p)}")
        fh.seek(0)
        shape, fortran, dtype = _header(fh, where, error)
        check_real_array(np.empty(0, dtype), where, error)
        need, have = _nbytes(shape, dtype), os.fstat(fh.fileno()).st_size - fh.tell()
        if need != have:
            raise error(f"{where}: its header states a {shape} array of {dtype} ({need} bytes), but the file holds "
                        f"{have} bytes of data; it is truncated or not what it claims")
        if need > max_bytes:
            raise error(f"{where} holds a {shape} array of {need / 1e9:.3g} GB, more than the {max_bytes / 1e9:.3g} "
                        "GB mccb reads")
        data = np.fromfile(fh, dtype=dtype, count=math.prod(shape))
    arr = data.reshape(shape, order="F" if fortran else "C").astype(float)
    if ndim is not None and arr.ndim != ndim:
        raise error(f"{where} must hold a {ndim}-D array, got shape {arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        first = tuple(int(i) + 1 for i in np.argwhere(~np.isfinite(arr))[0])
        raise error(f"{where} holds NaN or inf, first at index {first} (counting from 1)")
    return arr


class NpzArchive:
    """An ``.npz`` archive opened for checked reading (a context manager).

    Opening it reads the zip directory and each entry's ``.npy`` header only: every entry must
    be named by ``allowed`` (an unknown one is refused unread, whatever its size), hold real
    numbers or text (no objects), and its header's size must equal the size the zip directory
    states, whose sum may not pass ``max_bytes``. :meth:`read` then inflates one entry, at most
    its stated size.

    Args:
        path: The file.
        where: What the messages call it (``"skill file s.npz"``).
        allowed: The entry names (without ``.npy``) the format has: a collection, or a predicate.
        max_bytes: The most all entries may hold, inflated.
        error: The exception type raised.
        kinds: The dtype kinds an entry may have (``"iuf"`` numbers, ``"U"`` text).

    Attributes:
        headers: ``{name: (shape, dtype)}`` of every entry.
    """

    def __init__(self, path: str | os.PathLike, where: str, allowed: Collection[str] | Callable[[str], bool],
                 max_bytes: int = MAX_ARRAY_BYTES, error: type[Exception] = InvalidInputError,
                 kinds: str = "iufU") -> None:
        self.path, self.where, self.error = Path(path), where, error
        is_allowed = allowed if callable(allowed) else allowed.__contains__
        try:
            self._zip = zipfile.ZipFile(self.path)
        except (*_ZIP_ERRORS, ValueError):
            raise error(f"{where} is not an .npz archive: it is {describe_file(self.path)}") from None
        try:
            self.headers = self._read_headers(is_allowed, max_bytes, kinds)
        except BaseException:
            self._zip.close()
            raise

    def _read_headers(self, is_allowed: Callable[[str], bool], max_bytes: int, kinds: str) -> dict:
        infos = self._zip.infolist()
        names = [i.filename[:-4] if i.filename.endswith(".npy") else i.filename for i in infos]
        unknown = [n for i, n in zip(infos, names) if not i.filename.endswith(".npy") or not is_allowed(n)]
        if unknown:
            shown = ", ".join(repr(n) for n in unknown[:5]) + (", ..." if len(unknown) > 5 else "")
            raise self.error(f"{self.where} holds {len(unknown)} entr{'y' if len(unknown) == 1 else 'ies'} that its "
                             f"format does not have ({shown}); refused unread")
        if len(set(names)) != len(names):
            raise self.error(f"{self.where} holds an entry twice")
        headers, total = {}, 0
        for info, name in zip(infos, names):
            if info.flag_bits & 0x1:
                raise self.error(f"{self.where}: entry {name!r} is encrypted")
            try:
                with self._zip.open(info) as fh:
                    shape, _, dtype = _header(fh, f"{self.where}: entry {name!r}", self.error)
                    start = fh.tell()
            except _ZIP_ERRORS as exc:
                raise self.error(f"{self.where}: entry {name!r} cannot be read ({exc})") from None
            if dtype.hasobject or dtype.kind not in kinds:
                what = "Python objects (pickles)" if dtype.hasobject else f"dtype {dtype}"
                raise self.error(f"{self.where}: entry {name!r} holds {what}; mccb reads "
                                 f"{'real numbers' if 'U' not in kinds else 'real numbers and text'} only")
            need = _nbytes(shape, dtype)
            if need != info.file_size - start:
                raise self.error(f"{self.where}: entry {name!r} states a {shape} array ({need} bytes) but holds "
                                 f"{info.file_size - start}; the file is corrupt or not what it claims")
            total += need
            if total > max_bytes:
                raise self.error(f"{self.where} holds more than {max_bytes / 1e9:.3g} GB of arrays, more than such "
                                 "a file may")
            headers[name] = (shape, dtype)
        return headers

    def read(self, name: str) -> np.ndarray:
        """Entry ``name``, inflated (at most the size its header stated)."""
        if name not in self.headers:
            raise self.error(f"{self.where}: entry {name!r} is missing")
        try:
            with self._zip.open(name + ".npy") as fh:
                return np.lib.format.read_array(fh, allow_pickle=False, max_header_size=_MAX_HEADER)
        except (*_ZIP_ERRORS, ValueError) as exc:
            raise self.error(f"{self.where}: entry {name!r} is corrupt ({exc})") from None

    def read_all(self, names: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        return {n: self.read(n) for n in (self.headers if names is None else names)}

    def close(self) -> None:
        self._zip.close()

    def __enter__(self) -> "NpzArchive":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

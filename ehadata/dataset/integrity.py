"""What HDF5's chunk checksums do not cover: a metadata digest, and storage outside the file.

Fletcher-32 covers the chunks of numeric variables only. Attributes live in object headers and
the strings of netCDF-4 string variables in the global heap, where no HDF5 filter applies. So
the writer of a dataset or shard stores, last together with ``complete``, the root attribute
``metadata_sha256``: JSON ``{"objects": {...}, "sha256": ...}`` mapping ``"/"`` (the root
attributes but ``metadata_sha256`` and ``complete``) and every variable to the SHA-256 of its
datatype, shape, attributes (but the HDF5 dimension-scale bookkeeping) and, for every variable
but the signals, its values; ``sha256`` is the digest of the ``objects`` text itself, so that
damage to the digest is not blamed on a variable. :func:`metadata_problems` recomputes it and
names what changed.

A file whose variables would read another file's bytes (HDF5 external storage, virtual-dataset
sources, soft or external links) is refused before any of its data is read
(:func:`storage_problems`): ehadata never writes one.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping

import h5py
import numpy as np

from ehadata.dataset.schema import SCALE_ATTRIBUTES, set_text, signal_names, text

DIGEST_ATTRIBUTE = "metadata_sha256"
#: Root attributes outside the digest (written after it).
UNDIGESTED = (DIGEST_ATTRIBUTE, "complete")
ROOT = "/"


def _feed(h, tag: str, value) -> None:
    """Add one tagged value (attribute or array) to the hash, unambiguously."""
    a = np.asarray(value)
    if a.dtype.kind in "OSU":  # fixed-length (bytes), variable-length (bytes or str)
        items = [x.encode("utf-8") if isinstance(x, str) else bytes(x) for x in a.ravel()]
        payload = b"".join(len(x).to_bytes(8, "little") + x for x in items)
        kind = "text"
    else:
        payload = np.ascontiguousarray(a).tobytes()
        kind = a.dtype.str
    h.update(f"{tag}\x00{kind}\x00{a.shape}\x00{len(payload)}\x00".encode("utf-8"))
    h.update(payload)


def _object_digest(obj, *, values: bool) -> str:
    h = hashlib.sha256()
    if isinstance(obj, h5py.Dataset):
        h.update(f"{obj.dtype.str}{obj.shape}".encode("utf-8"))
    skip = SCALE_ATTRIBUTES + (UNDIGESTED if isinstance(obj, h5py.File) else ())
    for key in sorted(obj.attrs):
        if key not in skip:
            try:
                value = obj.attrs[key]
            except (OSError, KeyError) as exc:  # HDF5's own metadata checksums
                raise OSError(f"attribute {key!r}: {_first_line(exc)}") from None
            _feed(h, key, value)
    if values:
        _feed(h, "values", obj[()])
    return h.hexdigest()


def written_digest(attributes: Mapping[str, object], *, dtype: np.dtype | None = None,
                   shape: tuple[int, ...] = (), values: np.ndarray | None = None) -> str:
    """The digest :func:`metadata_digests` gives an object, from what its writer wrote.

    ``attributes`` are the values written (text as the encoded bytes of
    :func:`~ehadata.dataset.schema.set_text`), but the undigested ones; ``dtype`` and
    ``shape`` those of a variable (None for the root); ``values`` its values, for every
    variable but the signals. A writer that keeps what it wrote thus needs not read it back.
    """
    h = hashlib.sha256()
    if dtype is not None:
        h.update(f"{np.dtype(dtype).str}{tuple(shape)}".encode("utf-8"))
    for key in sorted(attributes):
        _feed(h, key, attributes[key])
    if values is not None:
        _feed(h, "values", values)
    return h.hexdigest()


def _first_line(exc: BaseException) -> str:
    return str(exc).strip("'\"").splitlines()[0] if str(exc) else type(exc).__name__


def _objects_digest(objects: dict[str, str]) -> str:
    return hashlib.sha256(json.dumps(objects, separators=(",", ":")).encode("utf-8")).hexdigest()


def metadata_digests(f: h5py.File) -> dict[str, str]:
    """Digest of the root attributes (``"/"``) and of every variable, in file order."""
    signals = set(signal_names(f))
    out = {ROOT: _object_digest(f, values=False)}
    for name in f:
        out[name] = _object_digest(f[name], values=name not in signals)
    return out


def write_digest(f: h5py.File, objects: dict[str, str] | None = None) -> None:
    """Store :data:`DIGEST_ATTRIBUTE` (call it once everything else but ``complete`` is written).

    ``objects``: the digests of :func:`metadata_digests`, in its order, when the writer made
    them from what it wrote (:func:`written_digest`); None: they are read from the file.
    """
    objects = metadata_digests(f) if objects is None else objects
    set_text(f, DIGEST_ATTRIBUTE, json.dumps({"objects": objects, "sha256": _objects_digest(objects)},
                                             separators=(",", ":")))


def _where(name: str) -> str:
    return "the root attributes" if name == ROOT else f"variable {name!r}"


def metadata_problems(f: h5py.File) -> list[str]:
    """Differences between the file's metadata and its :data:`DIGEST_ATTRIBUTE` (empty if none)."""
    if DIGEST_ATTRIBUTE not in f.attrs:
        return [f"damaged: the {DIGEST_ATTRIBUTE} attribute is missing"]
    try:
        stored = json.loads(text(f.attrs[DIGEST_ATTRIBUTE]))
        objects = stored["objects"]
        sound = isinstance(objects, dict) and _objects_digest(objects) == stored["sha256"]
    except (OSError, ValueError, KeyError, TypeError, UnicodeDecodeError):
        sound = False
    if not sound:
        return [f"damaged: the {DIGEST_ATTRIBUTE} attribute is not the one written (it fails its own checksum)"]
    signals = set(signal_names(f))
    problems = []
    for name in dict.fromkeys([ROOT, *f, *objects]):
        if name not in objects:
            problems.append(f"{_where(name)} is not in {DIGEST_ATTRIBUTE}: it was added after the file "
                            f"was written")
            continue
        if name != ROOT and name not in f:
            problems.append(f"damaged: {_where(name)} is missing")
            continue
        try:
            now = (_object_digest(f, values=False) if name == ROOT
                   else _object_digest(f[name], values=name not in signals))
        except (OSError, ValueError, KeyError, RuntimeError, TypeError) as exc:
            problems.append(f"damaged: {_where(name)} cannot be read ({_first_line(exc)})")
            continue
        if now != objects[name]:
            what = ("the root attributes" if name == ROOT else
                    f"the attributes of variable {name!r}" if name in signals else
                    f"the attributes or values of variable {name!r}")
            problems.append(f"damaged: {what} differ from those written ({DIGEST_ATTRIBUTE} does not match)")
    return problems


def storage_problems(f: h5py.File) -> list[str]:
    """Members of the root group that are links, or read bytes from outside the file."""
    problems = []
    for name in f:
        try:
            problems += _foreign(f, name)
        except (OSError, KeyError, ValueError, RuntimeError) as exc:  # HDF5's own metadata checksums
            problems.append(f"damaged: variable {name!r} cannot be opened ({_first_line(exc)})")
    return problems


def _foreign(f: h5py.File, name: str) -> list[str]:
    """Why member ``name`` would read bytes from outside the file (empty if it would not)."""
    link = f.get(name, getlink=True)
    if not isinstance(link, h5py.HardLink):
        return [f"refused: {name!r} is an HDF5 {type(link).__name__} (to another object or file); "
                f"ehadata files hold every variable themselves"]
    obj = f[name]
    if not isinstance(obj, h5py.Dataset):
        return []
    plist = obj.id.get_create_plist()
    if plist.get_layout() == h5py.h5d.VIRTUAL:
        return [f"refused: variable {name!r} is an HDF5 virtual dataset (its data come from other files); "
                f"ehadata files hold every variable themselves"]
    if plist.get_external_count():
        return [f"refused: variable {name!r} uses HDF5 external storage (its data are bytes of another "
                f"file); ehadata files hold every variable themselves"]
    return []

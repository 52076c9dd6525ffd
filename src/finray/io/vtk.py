"""VTK XML files ParaView opens: ``.vti`` image data with cell arrays, ``.pvd`` time series.

No dependency beyond NumPy and the standard library. The arrays follow the XML header as
``appended`` raw data (VTK file format, "XML File Formats": section "Appended data", and
"Compressed data" for the block layout of ``vtkZLibDataCompressor``), with a ``UInt64``
header type. Each array is a zlib container of 1 MiB blocks. A block that deflate shrinks to
less than half (judged by its first 8 KiB: the ``solid`` mask away from the bodies, all
zeros) is deflated at level 1; any other (the float fields, which deflate by only 7-25%, at
about 20 MB/s on these cores) is stored at level 0, which costs a copy. The result is
about two thirds of the former inline base64 files. ``compress=False`` writes plain appended
arrays (a ``UInt64`` byte count, then the values).

2D fields are written as one layer of cells (``WholeExtent`` ``0 nx 0 ny 0 0``). Array values
run with x fastest, as VTK expects; the ``TimeValue`` field array carries the simulated time.

:func:`read_vti` and :func:`read_pvd` read back what these writers produce, and the inline
base64 ``binary`` files that finray wrote before (the run reports and ``finray animate`` use
them), not arbitrary VTK files.
"""

from __future__ import annotations

import base64
import dataclasses
import zlib
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Sequence

import numpy as np

from finray.errors import FinrayError
from finray.io.output import atomic_write_bytes, atomic_write_text

__all__ = ["write_vti", "read_vti", "write_pvd", "read_pvd", "ImageData", "unfold_mirrors", "prune_snapshots"]

_VTK_TYPES = {np.dtype("float32"): "Float32", np.dtype("float64"): "Float64", np.dtype("uint8"): "UInt8",
              np.dtype("int32"): "Int32", np.dtype("int64"): "Int64"}
_NP_TYPES = {v: k for k, v in _VTK_TYPES.items()}


@dataclasses.dataclass(frozen=True)
class ImageData:
    """Cell arrays on a uniform grid: ``arrays[name]`` has shape ``shape`` or ``shape + (ncomp,)``."""

    origin: tuple[float, ...]
    spacing: float
    shape: tuple[int, ...]
    arrays: dict[str, np.ndarray]
    time: float | None = None

    def coords(self, axis: int) -> np.ndarray:
        """Cell-centre coordinates along ``axis``."""
        return self.origin[axis] + self.spacing * (np.arange(self.shape[axis]) + 0.5)


#: how a field of a snapshot changes under a mirror: "vector" (a velocity: its normal component
#: flips), "pseudovector" (a vorticity: its tangential components flip; in 2D the one component
#: flips); any other field is an even scalar
_PARITY = {"velocity": "vector", "vorticity": "pseudovector"}


def unfold_mirrors(img: ImageData, symmetry: Sequence) -> ImageData:
    """The snapshot of a run computed on one side of symmetry planes, completed with its mirror
    images: ``symmetry`` the planes as face names (``"z-"``) or ``(axis, side)`` pairs (the
    ``grid.symmetry`` entry of ``run.json``). Each plane doubles the grid along its axis."""
    d = len(img.shape)
    origin, shape, arrays = list(img.origin), list(img.shape), dict(img.arrays)
    for f in symmetry:
        a, side = ("xyz".index(f[0]), 0 if f[1] == "-" else 1) if isinstance(f, str) else (int(f[0]), int(f[1]))
        for name, x in arrays.items():
            x = np.asarray(x)
            image = np.flip(x, axis=a).copy()
            kind = _PARITY.get(name, "vector" if x.ndim == d + 1 else "scalar")
            if kind == "vector" and x.ndim == d + 1:
                image[..., a] *= -1
            elif kind == "pseudovector":
                if x.ndim == d + 1:
                    image[..., [b for b in range(x.shape[-1]) if b != a]] *= -1
                else:
                    image *= -1
            arrays[name] = np.concatenate([image, x] if side == 0 else [x, image], axis=a)
        if side == 0:
            origin[a] -= shape[a] * img.spacing
        shape[a] *= 2
    return dataclasses.replace(img, origin=tuple(origin), shape=tuple(shape), arrays=arrays)


#: uncompressed size of one zlib block (VTK's readers take any block size from the header)
_BLOCK = 1 << 20
#: deflate a block when its first ``_PROBE`` bytes shrink below this fraction; store it otherwise
_DEFLATE_BELOW = 0.5
_PROBE = 1 << 13


def _little_endian_bytes(values: np.ndarray) -> bytes:
    return np.ascontiguousarray(values).astype(values.dtype.newbyteorder("<"), copy=False).tobytes()


def _deflates(block: memoryview) -> bool:
    """Whether deflate shrinks a block below ``_DEFLATE_BELOW``, judged by its first ``_PROBE``
    bytes."""
    probe = block[:_PROBE]
    return len(zlib.compress(probe, 1)) < _DEFLATE_BELOW * len(probe)


def _appended(values: np.ndarray, compress: bool) -> bytes:
    """One array as appended data: ``[n][bytes]`` or, compressed, ``[nblocks][block size]
    [last partial block size][compressed size of each block]`` then the zlib blocks (all
    header integers ``UInt64``)."""
    raw = _little_endian_bytes(values)
    if not compress:
        return np.uint64(len(raw)).astype("<u8").tobytes() + raw
    view = memoryview(raw)
    blocks = [view[i:i + _BLOCK] for i in range(0, len(raw), _BLOCK)]
    packed = [zlib.compress(b, 1 if _deflates(b) else 0) for b in blocks]
    header = np.array([len(blocks), _BLOCK, len(raw) % _BLOCK] + [len(c) for c in packed], "<u8")
    return header.tobytes() + b"".join(packed)


def _read_appended(data: memoryview, offset: int, dtype: np.dtype, compressed: bool) -> np.ndarray:
    u8 = np.dtype("<u8")
    le = np.dtype(dtype).newbyteorder("<")
    if not compressed:
        n = int(np.frombuffer(data, u8, 1, offset)[0])
        return np.frombuffer(data, le, n // le.itemsize, offset + 8).astype(dtype)
    nblocks, block, last = (int(v) for v in np.frombuffer(data, u8, 3, offset))
    sizes = np.frombuffer(data, u8, nblocks, offset + 24).astype(np.int64)
    parts, pos = [], offset + 24 + 8 * nblocks
    for c in sizes:
        parts.append(zlib.decompress(data[pos:pos + int(c)]))
        pos += int(c)
    raw = b"".join(parts)
    expected = (nblocks - 1) * block + (last or block) if nblocks else 0
    if len(raw) != expected:
        raise ValueError(f"compressed array at offset {offset}: {len(raw)} bytes, header says {expected}")
    return np.frombuffer(raw, le).astype(dtype)


def _decode(text: str, dtype: np.dtype) -> np.ndarray:
    """Inline base64 ``binary`` data (files written before the appended format)."""
    raw = base64.b64decode("".join(text.split()))
    n = int(np.frombuffer(raw[:8], "<u8")[0])
    return np.frombuffer(raw[8:8 + n], np.dtype(dtype).newbyteorder("<")).astype(dtype)


def _vtk_order(a: np.ndarray, d: int) -> tuple[np.ndarray, int]:
    """Flatten a (n0, n1[, n2][, ncomp]) array with x fastest; returns (values, ncomp)."""
    ncomp = 1 if a.ndim == d else a.shape[-1]
    spatial = tuple(reversed(range(d)))
    a = np.transpose(a, spatial + ((d,) if a.ndim > d else ()))
    return a.reshape(-1), ncomp


def write_vti(path: Path, origin: Sequence[float], spacing: float, shape: Sequence[int],
              cell_data: dict[str, np.ndarray], time: float | None = None, compress: bool = True) -> Path:
    """Write cell arrays (shape ``shape`` or ``shape + (ncomp,)``) as VTK ImageData, atomically."""
    shape = tuple(int(n) for n in shape)
    d = len(shape)
    if d not in (2, 3):
        raise ValueError(f"image data must be 2D or 3D, got shape {shape}")
    ext = " ".join(f"0 {shape[a]}" if a < d else "0 0" for a in range(3))
    org = " ".join(repr(float(origin[a])) if a < d else "0" for a in range(3))
    sp = " ".join([repr(float(spacing))] * 3)
    payload: list[bytes] = []
    offset = 0

    def array(vtk_type: str, name: str, ncomp: int, values: np.ndarray) -> str:
        nonlocal offset
        payload.append(_appended(values, compress))
        tag = (f'<DataArray type="{vtk_type}" Name="{name}" NumberOfComponents="{ncomp}" '
               f'NumberOfTuples="{values.size // ncomp}" format="appended" offset="{offset}"/>')
        offset += len(payload[-1])
        return tag

    compressor = ' compressor="vtkZLibDataCompressor"' if compress else ""
    lines = ['<?xml version="1.0"?>',
             f'<VTKFile type="ImageData" version="1.0" byte_order="LittleEndian" header_type="UInt64"{compressor}>',
             f'  <ImageData WholeExtent="{ext}" Origin="{org}" Spacing="{sp}">']
    if time is not None:
        lines += ["    <FieldData>", "      " + array("Float64", "TimeValue", 1, np.array([float(time)])),
                  "    </FieldData>"]
    lines += [f'    <Piece Extent="{ext}">', "      <CellData>"]
    for name, arr in cell_data.items():
        a = np.asarray(arr)
        if a.dtype not in _VTK_TYPES:
            a = a.astype(np.float32 if a.dtype.kind in "fb" else np.int64)
        if tuple(a.shape[:d]) != shape or a.ndim not in (d, d + 1):
            raise ValueError(f"cell array {name!r} has shape {a.shape}, expected {shape} or {shape} + (ncomp,)")
        values, ncomp = _vtk_order(a, d)
        lines.append("        " + array(_VTK_TYPES[a.dtype], name, ncomp, values))
    lines += ["      </CellData>", "    </Piece>", "  </ImageData>", '  <AppendedData encoding="raw">', "   _"]
    atomic_write_bytes(Path(path), ["\n".join(lines).encode("ascii"), *payload,
                                    b"\n  </AppendedData>\n</VTKFile>\n"])
    return Path(path)


def read_vti(path: Path) -> ImageData:
    """Read a file written by :func:`write_vti` (or by finray's former inline base64 writer)
    back into an :class:`ImageData`; :class:`~finray.errors.FinrayError` naming the file when
    it is not one (cut short, damaged, another compressor)."""
    try:
        return _read_vti(Path(path))
    except (ET.ParseError, zlib.error, ValueError, KeyError, IndexError, AttributeError, TypeError) as exc:
        raise FinrayError(f"{path} is not a snapshot finray can read ({type(exc).__name__}: {exc})") from None


def _read_vti(path: Path) -> ImageData:
    data = Path(path).read_bytes()
    cut = data.find(b"<AppendedData")
    if cut < 0:
        root, appended = ET.fromstring(data), None
    else:
        start = data.index(b"_", data.index(b">", cut)) + 1
        root, appended = ET.fromstring(data[:cut] + b"</VTKFile>"), memoryview(data)[start:]
    compressed = root.get("compressor") is not None
    if compressed and root.get("compressor") != "vtkZLibDataCompressor":
        raise ValueError(f"compressor {root.get('compressor')!r}: only vtkZLibDataCompressor is read here")

    def values(arr: ET.Element) -> np.ndarray:
        dtype = _NP_TYPES[arr.get("type")]
        if arr.get("format") == "appended":
            return _read_appended(appended, int(arr.get("offset")), dtype, compressed)
        return _decode(arr.text, dtype)

    img = root.find("ImageData")
    ext = [int(v) for v in img.get("WholeExtent").split()]
    n3 = [ext[2 * a + 1] - ext[2 * a] for a in range(3)]
    d = 3 if n3[2] > 0 else 2
    shape = tuple(n3[:d])
    origin = tuple(float(v) for v in img.get("Origin").split()[:d])
    spacing = float(img.get("Spacing").split()[0])
    time = None
    for arr in img.iter("DataArray"):
        if arr.get("Name") == "TimeValue":
            time = float(values(arr)[0])
    arrays = {}
    for arr in img.find("Piece").find("CellData").findall("DataArray"):
        ncomp = int(arr.get("NumberOfComponents", "1"))
        v = values(arr)
        rev = tuple(reversed(shape))
        a = v.reshape(rev + ((ncomp,) if ncomp > 1 else ()))
        a = np.transpose(a, tuple(reversed(range(d))) + ((d,) if ncomp > 1 else ()))
        arrays[arr.get("Name")] = a
    return ImageData(origin, spacing, shape, arrays, time)


def write_pvd(path: Path, entries: Sequence[tuple[float, str]]) -> Path:
    """A ParaView collection: ``entries`` are ``(time, file relative to the .pvd's folder)``."""
    lines = ['<?xml version="1.0"?>', '<VTKFile type="Collection" version="1.0" byte_order="LittleEndian">',
             "  <Collection>"]
    lines += [f'    <DataSet timestep="{float(t)!r}" group="" part="0" file="{f}"/>' for t, f in entries]
    lines += ["  </Collection>", "</VTKFile>", ""]
    atomic_write_text(Path(path), "\n".join(lines))
    return Path(path)


def read_pvd(path: Path) -> list[tuple[float, Path]]:
    """``(time, absolute path)`` of each data set of a ``.pvd`` collection, in file order."""
    path = Path(path)
    root = ET.parse(path).getroot()
    return [(float(ds.get("timestep")), path.parent / ds.get("file")) for ds in root.iter("DataSet")]


def prune_snapshots(out: Path, folder: str, pattern: str, entries: Sequence[dict], pvd: str) -> None:
    """A resumed run's snapshots: remove the files ``out/folder/pattern`` that ``entries`` (dicts
    with ``t`` and ``file``, relative to ``out``) do not list (written after the checkpoint the
    run resumes from), and rewrite the time series ``out/pvd`` from ``entries`` where there are
    entries or a file to correct."""
    out = Path(out)
    keep = {e["file"] for e in entries}
    if (out / folder).is_dir():
        for p in (out / folder).glob(pattern):
            if f"{folder}/{p.name}" not in keep:
                p.unlink()
    if entries or (out / pvd).exists():
        write_pvd(out / pvd, [(e["t"], e["file"]) for e in entries])

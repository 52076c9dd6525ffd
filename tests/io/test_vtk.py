"""VTK XML image data: the files carry the right number of values in VTK's order (x fastest,
components innermost), VTK's own reader opens them as ParaView would and finds the same
values, and they read back exactly; the former inline base64 files still read; the .pvd lists
the times."""

from __future__ import annotations

import base64
import xml.etree.ElementTree as ET
import zlib

import numpy as np
import pytest

from finray.errors import FinrayError
from finray.io.vtk import read_pvd, read_vti, write_pvd, write_vti


def _appended_arrays(path):
    """Independent decoder of VTK's appended raw data (UInt64 headers): for each DataArray its
    attributes and values, uncompressed ``[n][bytes]`` or zlib ``[nblocks][block][last]
    [sizes...][blocks]``."""
    data = path.read_bytes()
    cut = data.index(b"<AppendedData")
    root = ET.fromstring(data[:cut] + b"</VTKFile>")
    payload = data[data.index(b"_", cut) + 1:]
    zlib_blocks = root.get("compressor") == "vtkZLibDataCompressor"
    out = {}
    for arr in root.iter("DataArray"):
        assert arr.get("format") == "appended"
        o = int(arr.get("offset"))
        dtype = {"Float32": "<f4", "Float64": "<f8"}[arr.get("type")]
        if zlib_blocks:
            nb, block, last = np.frombuffer(payload[o:o + 24], "<u8").astype(int)
            sizes = np.frombuffer(payload[o + 24:o + 24 + 8 * nb], "<u8").astype(int)
            pos, raw = o + 24 + 8 * nb, b""
            for k, c in enumerate(sizes):
                part = zlib.decompress(payload[pos:pos + c])
                assert len(part) == (last if (k == nb - 1 and last) else block)
                raw, pos = raw + part, pos + c
        else:
            n = int(np.frombuffer(payload[o:o + 8], "<u8")[0])
            raw = payload[o + 8:o + 8 + n]
        out[arr.get("Name")] = (arr, np.frombuffer(raw, dtype))
    return root, out


@pytest.mark.parametrize("compress", [True, False])
@pytest.mark.parametrize("shape", [(5, 3), (4, 3, 2)])
def test_vti_has_vtk_order_and_reads_back(tmp_path, shape, compress):
    rng = np.random.default_rng(0)
    scalar = rng.standard_normal(shape).astype(np.float32)
    vector = rng.standard_normal(shape + (3,))
    origin = tuple(-1.0 - a for a in range(len(shape)))
    p = write_vti(tmp_path / "f.vti", origin, 0.25, shape, {"p": scalar, "u": vector}, time=1.5, compress=compress)

    root, arrays = _appended_arrays(p)
    assert root.get("type") == "ImageData" and root.get("header_type") == "UInt64"
    img = root.find("ImageData")
    ext = [int(v) for v in img.get("WholeExtent").split()]
    assert ext == [0, shape[0], 0, shape[1], 0, shape[2] if len(shape) == 3 else 0]
    assert [float(v) for v in img.get("Origin").split()][:len(shape)] == list(origin)
    ncells = int(np.prod(shape))
    p_vals = arrays["p"][1]
    u_vals = arrays["u"][1].reshape(ncells, 3)
    assert arrays["u"][0].get("NumberOfComponents") == "3" and arrays["u"][0].get("type") == "Float64"
    assert p_vals.size == ncells
    # cell (i, j[, k]) is at flat index i + nx (j + ny k)
    idx = (1, 2) if len(shape) == 2 else (3, 1, 1)
    flat = idx[0] + shape[0] * (idx[1] + (shape[1] * idx[2] if len(shape) == 3 else 0))
    assert p_vals[flat] == scalar[idx]
    np.testing.assert_array_equal(u_vals[flat], vector[idx])
    assert arrays["TimeValue"][1][0] == 1.5

    back = read_vti(p)
    assert back.shape == shape and back.time == 1.5 and back.spacing == 0.25
    np.testing.assert_array_equal(back.arrays["p"], scalar)
    np.testing.assert_array_equal(back.arrays["u"], vector)


@pytest.mark.parametrize("compress", [True, False])
def test_vtk_reads_the_files_as_paraview_does(tmp_path, compress):
    """VTK's own XML reader (the one ParaView uses) on a 3D file with arrays of several zlib
    blocks: a mask mostly zero (deflated) beside random floats (stored), sizes that end on a
    partial block and on a whole one."""
    io_xml = pytest.importorskip("vtkmodules.vtkIOXML")  # the reader alone: no rendering libraries needed
    from vtkmodules.util.numpy_support import vtk_to_numpy

    shape = (64, 64, 80)  # 327,680 cells: 1.25 MiB per float32 scalar, exactly 5 MiB per 4-vector
    rng = np.random.default_rng(1)
    solid = np.zeros(shape, np.float32)
    solid[20:30, 20:40, 10:50] = 1.0
    fields = {"solid": solid, "p": rng.standard_normal(shape).astype(np.float32),
              "w": rng.standard_normal(shape + (4,)).astype(np.float32)}
    p = write_vti(tmp_path / "f.vti", (0.5, -1.0, 2.0), 0.125, shape, fields, time=0.75, compress=compress)
    r = io_xml.vtkXMLImageDataReader()
    r.SetFileName(str(p))
    r.Update()
    out = r.GetOutput()
    assert out.GetDimensions() == (65, 65, 81)
    assert out.GetOrigin() == (0.5, -1.0, 2.0) and out.GetSpacing() == (0.125, 0.125, 0.125)
    assert vtk_to_numpy(out.GetFieldData().GetArray("TimeValue"))[0] == 0.75
    for name, a in fields.items():
        got = vtk_to_numpy(out.GetCellData().GetArray(name))
        want = np.transpose(a, (2, 1, 0) + ((3,) if a.ndim == 4 else ())).reshape(got.shape)
        np.testing.assert_array_equal(got, want)
    raw = sum(a.nbytes for a in fields.values())
    if compress:  # the mask deflates, the random floats are stored
        assert raw - solid.nbytes < p.stat().st_size < raw - 0.9 * solid.nbytes
    else:
        assert raw < p.stat().st_size < raw + 2000


def test_former_inline_base64_files_still_read(tmp_path):
    """A file as finray wrote them before the appended format: each array inline, base64 of
    (UInt64 byte count, values)."""
    def inline(values):
        raw = np.ascontiguousarray(values, "<f4").tobytes()
        return base64.b64encode(np.uint64(len(raw)).astype("<u8").tobytes() + raw).decode()

    p_cells = np.arange(12, dtype=np.float32).reshape(3, 4)  # VTK order: x fastest
    u_cells = np.arange(24, dtype=np.float32).reshape(3, 4, 2)
    t = base64.b64encode(np.uint64(8).astype("<u8").tobytes() + np.array([2.5], "<f8").tobytes()).decode()
    (tmp_path / "old.vti").write_text(f"""<?xml version="1.0"?>
<VTKFile type="ImageData" version="1.0" byte_order="LittleEndian" header_type="UInt64">
  <ImageData WholeExtent="0 4 0 3 0 0" Origin="1.0 2.0 0" Spacing="0.5 0.5 0.5">
    <FieldData>
      <DataArray type="Float64" Name="TimeValue" NumberOfTuples="1" format="binary">
        {t}
      </DataArray>
    </FieldData>
    <Piece Extent="0 4 0 3 0 0">
      <CellData>
        <DataArray type="Float32" Name="p" NumberOfComponents="1" format="binary">
          {inline(p_cells)}
        </DataArray>
        <DataArray type="Float32" Name="u" NumberOfComponents="2" format="binary">
          {inline(u_cells)}
        </DataArray>
      </CellData>
    </Piece>
  </ImageData>
</VTKFile>
""")
    img = read_vti(tmp_path / "old.vti")
    assert img.shape == (4, 3) and img.origin == (1.0, 2.0) and img.time == 2.5
    np.testing.assert_array_equal(img.arrays["p"], p_cells.T)
    np.testing.assert_array_equal(img.arrays["u"], np.transpose(u_cells, (1, 0, 2)))


def test_vti_rejects_a_field_of_the_wrong_shape(tmp_path):
    with pytest.raises(ValueError, match="'p' has shape"):
        write_vti(tmp_path / "f.vti", (0, 0), 1.0, (4, 3), {"p": np.zeros((3, 4))})


def test_pvd_lists_the_snapshots_with_their_times(tmp_path):
    write_pvd(tmp_path / "fields.pvd", [(0.5, "fields/a.vti"), (1.0, "fields/b.vti")])
    root = ET.parse(tmp_path / "fields.pvd").getroot()
    assert root.get("type") == "Collection"
    assert [d.get("file") for d in root.iter("DataSet")] == ["fields/a.vti", "fields/b.vti"]
    assert read_pvd(tmp_path / "fields.pvd") == [(0.5, tmp_path / "fields/a.vti"), (1.0, tmp_path / "fields/b.vti")]


def test_a_damaged_snapshot_is_refused_with_its_name(tmp_path):
    """A file cut short, one whose zlib block is damaged, and one with another compressor: a
    FinrayError naming the file, not a trace from the XML or zlib library."""
    good = write_vti(tmp_path / "good.vti", (0.0, 0.0), 0.1, (40, 30), {"p": np.arange(1200.0).reshape(40, 30)},
                     time=1.0)
    data = good.read_bytes()
    cases = {"short.vti": data[:len(data) // 3],
             "damaged.vti": data[:-200] + bytes(180) + data[-20:],
             "lz4.vti": data.replace(b"vtkZLibDataCompressor", b"vtkLZ4DataCompressor")}
    for name, content in cases.items():
        (tmp_path / name).write_bytes(content)
        with pytest.raises(FinrayError, match=rf"{name} is not a snapshot finray can read"):
            read_vti(tmp_path / name)
    with pytest.raises(FinrayError, match="only vtkZLibDataCompressor"):
        read_vti(tmp_path / "lz4.vti")
    assert read_vti(good).time == 1.0

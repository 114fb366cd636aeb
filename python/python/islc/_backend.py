"""`open_results`: an islc results directory (`manifest.json` + `.npy` tubes) as an xarray Dataset.

Coordinates come from the manifest: `t` (the sample times, in s) and one per state axis (`x`,
`y`, `theta`, `delta`, `v`, ... with their SI units), each with `units`, `periodic` and
`bounds` attributes. Each saved tube is one variable named `<kind>_<vehicle>` (`satisfaction_A`,
`corridor_B`, ...; an x–y projection of a higher-dimensional tube gets `_xy`), and each saved
x–y region one variable (`road`, `constraint_<vehicle>`). Nothing is read when the Dataset is
opened: every variable is a lazily indexed array that memory-maps its `.npy` file
(`numpy.load(mmap_mode="r")`) and reads only the slice asked for. Also available as
`xarray.open_dataset(dir, engine="islc")`. `to_zarr` writes the same Dataset as a Zarr v3
store (chunked by time row, zstd-compressed) for tools that read Zarr.
"""

from __future__ import annotations

import json
import os
import stat

import numpy as np
import xarray as xr
from xarray.backends import BackendArray, BackendEntrypoint
from xarray.core import indexing

from . import _islc

_KIND_DOC = {
    "satisfaction": "satisfaction tube (offline tube, replaced on [0, t_b] by the online one): the verdict is read from it",
    "offline": "offline reach-avoid tube R(G; C) over the whole horizon",
    "online": "online re-solve over [0, t_b] against the danger set",
    "corridor": "corridor: what lower-priority vehicles must avoid",
    "danger": "danger set this vehicle avoided (projected, inflated higher-priority corridors)",
}


class NpyArray(BackendArray):
    """A `.npy` file read on demand through a read-only memory map."""

    def __init__(self, path: str, shape, dtype: str):
        self.path = path
        self.shape = tuple(int(n) for n in shape)
        self.dtype = np.dtype(dtype)

    def __getitem__(self, key):
        return indexing.explicit_indexing_adapter(
            key, self.shape, indexing.IndexingSupport.BASIC, self._raw_indexing_method
        )

    def _raw_indexing_method(self, key):
        # Checked again when read (the directory may have changed since it was opened): a FIFO
        # or device would block or never end.
        if not stat.S_ISREG(os.lstat(self.path).st_mode):
            raise OSError(f"{self.path}: not a regular file (a link, FIFO, device or directory is never read)")
        a = np.load(self.path, mmap_mode="r")
        if a.shape != self.shape or a.dtype != self.dtype:
            raise ValueError(
                f"{self.path}: the file holds {a.dtype}{list(a.shape)}, the manifest says {self.dtype}{list(self.shape)}"
            )
        return np.array(a[key])


def _lazy(path: str, shape, dtype: str):
    return indexing.LazilyIndexedArray(NpyArray(path, shape, dtype))


def open_results(directory) -> xr.Dataset:
    """Open an `islc verify` results directory as a lazily loaded `xarray.Dataset`.

    The directory is untrusted input, read through islc's guarded reader as the CLI reads it:
    vehicle names must be plain identifiers and every file a plain `.npy` name of a regular file
    inside the directory with the manifest's shape (`OSError` otherwise; no FIFO, device or link
    is opened).
    """
    directory = os.fspath(directory)
    # Validated by islc (no path of the manifest is joined unchecked); coordinates as it computes them.
    doc = json.loads(_islc.results_json(directory))
    m, axes = doc["manifest"], doc["axes"]
    names = [a["name"] for a in axes]
    coords = {
        "t": xr.Variable(("t",), np.asarray(m["times"], dtype=np.float64), {"units": "s", "long_name": "time"}),
    }
    for a in axes:
        attrs = {"units": a["unit"], "periodic": int(a["periodic"]), "bounds": list(a["bounds"])}
        if a["periodic"]:
            attrs["comment"] = "periodic axis: the upper bound is not a node"
        coords[a["name"]] = xr.Variable((a["name"],), np.asarray(a["values"], dtype=np.float64), attrs)

    data_vars = {}
    for e in m["tubes"]:
        dims = ("t",) + tuple(names[i] for i in e["axes"])
        if len(dims) != len(e["shape"]):
            raise ValueError(f"{e['file']}: shape {e['shape']} does not match axes {dims}")
        name = f"{e['kind']}_{e['vehicle']}"
        if len(e["axes"]) < len(names):
            name += "_xy"
        attrs = {
            "vehicle": e["vehicle"],
            "kind": e["kind"],
            "file": e["file"],
            "long_name": f"{e['vehicle']} {_KIND_DOC.get(e['kind'], e['kind'])}",
            "comment": "value function: the set is where the value is <= 0",
        }
        data_vars[name] = xr.Variable(dims, _lazy(os.path.join(directory, e["file"]), e["shape"], e["dtype"]), attrs)
    pos = tuple(names[i] for i in m["position_axes"])
    for r in m.get("regions", []):
        name = r["kind"] if r.get("vehicle") is None else f"{r['kind']}_{r['vehicle']}"
        attrs = {"kind": r["kind"], "file": r["file"], "comment": "implicit surface: the region is where the value is <= 0"}
        if r.get("vehicle") is not None:
            attrs["vehicle"] = r["vehicle"]
        data_vars[name] = xr.Variable(pos, _lazy(os.path.join(directory, r["file"]), r["shape"], r["dtype"]), attrs)

    attrs = {
        "islc_version": m["islc_version"],
        "format_version": m["format_version"],
        "vehicles": list(m["vehicles"]),
        "position_axes": list(pos),
        "source": "islc verify",
    }
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def to_zarr(directory, store, *, compression_level: int = 3) -> xr.Dataset:
    """Write a results directory as a Zarr v3 store (needs the `zarr` package, >= 3).

    Every tube is chunked by time row (one chunk per sample time, the whole grid in it) and
    compressed with zstd at `compression_level`; coordinates, units and attributes are those of
    `open_results`, so `xarray.open_zarr(store)` gives the same Dataset. The `.npy` directory is
    left as it is. Returns the Dataset opened lazily from the new store.
    """
    import zarr

    ds = open_results(directory)
    encoding = {}
    for name, v in ds.data_vars.items():
        chunks = tuple(1 if d == "t" else n for d, n in zip(v.dims, v.shape))
        encoding[name] = {"chunks": chunks, "compressors": [zarr.codecs.ZstdCodec(level=compression_level)]}
    # Variables are read (through their memory maps) one chunk at a time as they are written.
    ds.to_zarr(os.fspath(store), zarr_format=3, mode="w-", encoding=encoding, consolidated=False)
    return xr.open_zarr(os.fspath(store), consolidated=False)


class IslcBackendEntrypoint(BackendEntrypoint):
    """`xarray.open_dataset(results_dir, engine="islc")`."""

    description = "islc verify results directories (manifest.json + .npy tubes)"
    open_dataset_parameters = ("filename_or_obj", "drop_variables")

    def open_dataset(self, filename_or_obj, *, drop_variables=None):
        ds = open_results(filename_or_obj)
        if drop_variables:
            ds = ds.drop_vars(list(drop_variables))
        return ds

    def guess_can_open(self, filename_or_obj):
        try:
            return os.path.isfile(os.path.join(os.fspath(filename_or_obj), "manifest.json"))
        except TypeError:
            return False

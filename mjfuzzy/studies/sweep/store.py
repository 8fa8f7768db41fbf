"""A sweep's results on disk: one xarray Dataset in Zarr, written a cell at a time.

Layout (``DIR/results.zarr``, read with ``xarray.open_zarr``):

* dimensions: the axis names (a grid) or ``sample`` (a random design), then ``seed``;
* per-episode variables (:data:`~mjfuzzy.studies.sweep.cell.EPISODE_VARS`) over all of
  them, one chunk per cell; ``cell_key`` over the cells: the 63-bit hash of the cell's
  resolved configuration once the cell is stored, 0 before;
* ``attrs``: the resolved spec (``spec``, JSON), package versions and the machine.

The store is made once with every variable's metadata and no data. A finished cell is
written chunk by chunk (see :meth:`SweepStore.write_cell`), its ``cell_key`` last: a cell
whose key is set is complete, and a kill loses at most the cells not yet written. Only
the process that runs the sweep writes, so workers need no access to the folder. Zarr
format 2: a stable specification for every dtype used here (format 3 has none yet for
fixed-length strings, the text axes).

Why not ``Dataset.to_zarr(region=...)`` per cell: it opens and checks the store on every
call (~21 ms per cell measured here with 13 variables; the chunk files written directly
take ~1 ms, and a pendulum cell of 8 episodes simulates in ~0.15 s).
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ...errors import ConfigError
from ...loop.outputs import SWEEP_STORE
from ...loop.results import package_versions
from .cell import EPISODE_VARS
from .spec import SweepSpec, _keyed, cell_key

__all__ = ["SweepStore", "STORE_NAME"]

STORE_NAME = SWEEP_STORE  # the name result folders are checked against
_UMASK = os.umask(0)
os.umask(_UMASK)


def _attrs(spec: SweepSpec) -> dict:
    return {"spec": json.dumps(spec.describe()), "versions": json.dumps(package_versions()),
            "machine": json.dumps({"node": platform.node(), "system": platform.system(),
                                   "machine": platform.machine(),
                                   "processor": platform.processor()})}


def _create_store(path: Path, spec: SweepSpec) -> None:
    """Write the store's metadata and coordinates; no data chunk (a cell not stored reads
    as its variables' fill values).

    Written with zarr directly in the layout xarray reads (``_ARRAY_DIMENSIONS``,
    ``coordinates``, consolidated metadata): the same store through ``Dataset.to_zarr``
    of a lazy template takes ~0.13 s against ~0.04 s here, a fixed cost of every sweep.
    """
    import zarr  # deferred: zarr: only for sweep stores

    dims, shape, S = spec.dims, spec.shape, spec.seeds
    g = zarr.open_group(str(path), mode="w-", zarr_format=2)
    g.attrs.update(_attrs(spec))

    def put(name, values, dim_names, attrs=None):
        values = np.asarray(values)
        a = g.create_array(name, shape=values.shape, dtype=values.dtype, compressors=None,
                           fill_value=None, attributes={"_ARRAY_DIMENSIONS": list(dim_names),
                                                        **(attrs or {})})
        a[...] = values
    put("seed", np.arange(S), ["seed"])
    coordinates = {}
    if spec.design == "grid":
        for a in spec.axes:
            put(a.name, np.asarray(a.values), [a.name])
    else:
        put("sample", np.arange(shape[0]), ["sample"])
        for a in spec.axes:
            put(a.name, np.asarray(a.values), ["sample"])
        coordinates = {"coordinates": " ".join(a.name for a in spec.axes)}
    cell_chunks = (1,) * len(shape)
    for name, (dtype, fill, meaning) in EPISODE_VARS.items():
        attrs = {"_ARRAY_DIMENSIONS": [*dims, "seed"], "long_name": meaning, **coordinates}
        if name == "status":
            attrs.update(flag_values=[0, 1, 2, 3],
                         flag_meanings="settled not_settled diverged limit")
        g.create_array(name, shape=shape + (S,), chunks=cell_chunks + (S,), dtype=dtype,
                       fill_value=fill, compressors=None, attributes=attrs)
    g.create_array("cell_key", shape=shape, chunks=cell_chunks, dtype="uint64",
                   fill_value=None, compressors=None,  # unmasked: 0 = not stored
                   attributes={"_ARRAY_DIMENSIONS": list(dims), **coordinates,
                               "long_name": "hash of the cell's resolved config; 0 while the "
                                            "cell is not stored"})
    zarr.consolidate_metadata(str(path))


class SweepStore:
    """The Zarr store of one sweep.

    Use :meth:`open` (create, reuse or rebuild), then :meth:`write_cell` per finished cell.
    """

    def __init__(self, path: Path, spec: SweepSpec):
        self.path = Path(path)
        self.spec = spec
        self.keys = {index: cell_key(spec.base, values) for index, values in spec.cells()}

    # ------------------------------------------------------------------ opening
    @classmethod
    def open(cls, path, spec: SweepSpec, force: bool = False) -> SweepStore:
        """The store at ``path`` for ``spec``: made if absent; reused if it holds this
        sweep (cells already stored are kept); rebuilt keeping the matching cells if only
        axis values changed.

        Raises
        ------
        ConfigError
            The store holds another sweep (other scenario, plant, steps, seeds, design or
            axes) and ``force`` is False.
        """
        store = cls(path, spec)
        path = store.path
        if path.exists() and force:
            shutil.rmtree(path)
        if not path.exists():
            store._create(path)
            return store
        old = store._read_spec(path)
        mine = spec.describe()
        if _keyed(old["base"]) != _keyed(mine["base"]) or \
                [a["name"] for a in old["axes"]] != [a["name"] for a in mine["axes"]] or \
                [(a["kind"], a["scale"]) for a in old["axes"]] != \
                [(a["kind"], a["scale"]) for a in mine["axes"]]:
            raise ConfigError(f"{path} holds another sweep ({_differs(old, mine)}); give "
                              "another --out, or --force to discard its results")
        if [a["values"] for a in old["axes"]] != [a["values"] for a in mine["axes"]]:
            store._rebuild(path)
        return store

    def _read_spec(self, path: Path) -> dict:
        import zarr  # deferred: zarr: only for sweep stores

        try:
            attrs = zarr.open_group(str(path), mode="r").attrs
            return json.loads(attrs["spec"])
        except Exception as exc:  # noqa: BLE001 - any unreadable store is the same error
            raise ConfigError(f"{path} is not a sweep store mjfuzzy can read ({exc}); give "
                              "another --out, or --force to replace it") from None

    def _create(self, path: Path) -> None:
        tmp = path.with_name(f".{path.name}.partial")
        shutil.rmtree(tmp, ignore_errors=True)
        _create_store(tmp, self.spec)
        tmp.rename(path)

    def _rebuild(self, path: Path) -> None:
        """A store for the new axis values holding the old store's cells that still
        belong (same key), in place of the old one."""
        import xarray as xr  # deferred: xarray: ~0.5 s to import, only for sweeps

        with xr.open_zarr(str(path), mask_and_scale=False, chunks=None) as ds:
            old = ds.load()
        old_index = {int(k): idx for idx, k in np.ndenumerate(old["cell_key"].values) if k}
        new = path.with_name(f".{path.name}.new")
        shutil.rmtree(new, ignore_errors=True)
        fresh = SweepStore(new, self.spec)
        fresh._create(new)
        arrays = fresh._open_arrays()
        keys = np.zeros(self.spec.shape, np.uint64)
        data = {k: np.full(self.spec.shape + (self.spec.seeds,), fill, dtype)
                for k, (dtype, fill, _) in EPISODE_VARS.items()}
        for index, key in self.keys.items():
            if key in old_index:
                src = old_index[key]
                for k in data:
                    data[k][index] = old[k].values[src]
                keys[index] = key
        for k, v in data.items():
            arrays[k][...] = v
        arrays["cell_key"][...] = keys
        fresh.close()
        gone = path.with_name(f".{path.name}.old")
        shutil.rmtree(gone, ignore_errors=True)
        path.rename(gone)
        new.rename(path)
        shutil.rmtree(gone, ignore_errors=True)

    def versions(self) -> dict:
        """The package versions the store was made with."""
        import zarr  # deferred: zarr: only for sweep stores

        return json.loads(zarr.open_group(str(self.path), mode="r").attrs["versions"])

    # ------------------------------------------------------------------ cells
    def done(self) -> set:
        """Indices of the cells stored with this spec's key."""
        import zarr  # deferred: zarr: only for sweep stores

        stored = zarr.open_array(str(self.path / "cell_key"), mode="r")[...]
        return {index for index, key in self.keys.items() if int(stored[index]) == key}

    def _open_arrays(self) -> dict:
        import zarr  # deferred: zarr: only for sweep stores

        g = zarr.open_group(str(self.path), mode="r+")
        return {k: g[k] for k in (*EPISODE_VARS, "cell_key")}

    def write_cell(self, index: tuple, result: dict) -> None:
        """Store one finished cell: its variables, then its key.

        Each variable of a cell is one chunk (the whole ``seed`` dimension) of an
        uncompressed, unfiltered Zarr v2 array, whose chunk file is by the format's
        specification the C-order little-endian bytes under the name ``i.j.0``; so they
        are written here directly, each to a temporary file renamed into place (a reader
        sees a chunk whole or not at all). Through zarr's asynchronous API the same cell
        took ~8-10 ms (13 arrays), ~9% of a pendulum sweep (``python
        benchmarks/sweep.py``); this way ~1 ms. The tests read every stored cell back
        through zarr and xarray and compare it with the cell's results.
        """
        name = ".".join(str(i) for i in index)
        for k, (dtype, _, _) in EPISODE_VARS.items():
            data = np.asarray(result[k], dtype=np.dtype(dtype).newbyteorder("<"))
            if data.shape != (self.spec.seeds,):
                raise ValueError(f"cell {index}: {k} has shape {data.shape}, expected "
                                 f"({self.spec.seeds},)")
            _put(self.path / k / f"{name}.0", data.tobytes())
        _put(self.path / "cell_key" / name,
             np.asarray(self.keys[index], dtype="<u8").tobytes())

    def close(self) -> None:
        for stale in self.path.glob("*/.*.partial"):  # from a kill in the middle of a write
            stale.unlink(missing_ok=True)

    def dataset(self):
        """The store as an xarray Dataset (loaded), integer variables as stored (-1: none
        or not run; a plain ``xarray.open_zarr`` masks them to NaN instead)."""
        import xarray as xr  # deferred: xarray: ~0.5 s to import, only for sweeps

        with xr.open_zarr(str(self.path), mask_and_scale=False, chunks=None) as ds:
            return ds.load()


def _put(path: Path, data: bytes) -> None:
    """``data`` into ``path`` via a temporary file in the same folder and a rename."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # as an ordinary file (mkstemp makes it 0600)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _differs(old: dict, new: dict) -> str:
    """What differs between two sweeps' descriptions, in a few words."""
    ob, nb = _keyed(old["base"]), _keyed(new["base"])
    keys = [k for k in sorted(set(ob) | set(nb)) if ob.get(k) != nb.get(k)]
    if keys:
        return "; ".join(f"{k}: {ob.get(k)!r} there, {nb.get(k)!r} here" for k in keys[:3])
    return (f"axes {[a['name'] for a in old['axes']]} there, "
            f"{[a['name'] for a in new['axes']]} here")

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

Changing a sweep's axes. A store is one dense grid (or one design's samples) over its own
spec's values, and its report describes that spec, so a store is never the union of two
sweeps (the union of two grids holds cells neither ran). A rerun whose axes only add
values rebuilds the store around the stored cells (each kept by its key); one whose axes
no longer reach some stored cell (a value removed or changed, other samples) is refused
in one line, nothing changed, unless ``--force``, which discards the store and recomputes
every cell (its documented meaning). Other axes, another scenario, plant, steps or seeds
are another sweep: refused the same way.

The store is whole or absent under its final name: it is made in ``.results.zarr.partial``
and renamed into place; a rebuild writes ``.results.zarr.new``, moves the old store to
``.results.zarr.old`` and the new one into place; a killed sweep's staging is removed (or
the earlier store moved back) by the next sweep in that folder (:func:`recover`).

Why not ``Dataset.to_zarr(region=...)`` per cell: it opens and checks the store on every
call (~21 ms per cell measured here with 13 variables; the chunk files written directly
take ~1 ms, and a pendulum cell of 8 episodes simulates in ~0.15 s).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import platform
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ...errors import ConfigError
from ...loop.results import package_versions
from ...output.staging import SWEEP_STORE
from .cell import ADDED_0_7, EPISODE_VARS
from .integrity import check_status, check_store, read_attrs
from .spec import SweepSpec, _keyed, cell_key

__all__ = ["SweepStore", "STORE_NAME", "recover"]

log = logging.getLogger("mjfuzzy.sweep")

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
    for name in EPISODE_VARS:
        _episode_array(g, name, spec, coordinates)
    g.create_array("cell_key", shape=shape, chunks=cell_chunks, dtype="uint64",
                   fill_value=None, compressors=None,  # unmasked: 0 = not stored
                   attributes={"_ARRAY_DIMENSIONS": list(dims), **coordinates,
                               "long_name": "hash of the cell's resolved config; 0 while the "
                                            "cell is not stored"})
    zarr.consolidate_metadata(str(path))


def _episode_array(g, name: str, spec: SweepSpec, coordinates: dict) -> None:
    """Create the empty per-episode array ``name`` in group ``g`` (one chunk a cell)."""
    dtype, fill, meaning = EPISODE_VARS[name]
    attrs = {"_ARRAY_DIMENSIONS": [*spec.dims, "seed"], "long_name": meaning, **coordinates}
    if name == "status":
        attrs.update(flag_values=[0, 1, 2, 3], flag_meanings="settled not_settled diverged limit")
    g.create_array(name, shape=spec.shape + (spec.seeds,),
                   chunks=(1,) * len(spec.shape) + (spec.seeds,), dtype=dtype,
                   fill_value=fill, compressors=None, attributes=attrs)


def _upgrade(path: Path, spec: SweepSpec) -> int:
    """A store made before 0.7.0 given the variables it lacks (:data:`ADDED_0_7`), its
    cells marked not stored, so the sweep reruns them (a cell's numbers are the same
    bits every run: only the new metrics are added). Returns how many cells it had."""
    import zarr  # deferred: zarr: only for sweep stores

    # what xarray reads (the consolidated metadata), not the folders: an upgrade killed
    # after it made some arrays is finished by the next one
    listed = json.loads((path / ".zmetadata").read_text()).get("metadata", {})
    missing = [k for k in ADDED_0_7 if f"{k}/.zarray" not in listed]
    if not missing:
        return 0
    g = zarr.open_group(str(path), mode="r+", zarr_format=2)
    coordinates = {} if spec.design == "grid" else \
        {"coordinates": " ".join(a.name for a in spec.axes)}
    keys = g["cell_key"]
    stored = int(np.count_nonzero(keys[...]))
    keys[...] = np.zeros(keys.shape, keys.dtype)  # first: no cell is kept without them
    for name in missing:
        if not (path / name).is_dir():
            _episode_array(g, name, spec, coordinates)
    zarr.consolidate_metadata(str(path))
    log.warning("mjfuzzy sweep: %s was made before mjfuzzy 0.7.0 and lacks %s; its %d "
                "stored cell(s) are run again to add them (the same numbers otherwise)",
                path, ", ".join(missing), stored)
    return stored


def _staging(path: Path, kind: str) -> Path:
    """``.results.zarr.partial`` (a new store), ``.new`` (a rebuild), ``.old`` (the store a
    rebuild replaces)."""
    return path.with_name(f".{path.name}.{kind}")


def recover(path) -> None:
    """Clear a killed sweep's staging beside store ``path`` (call it holding the folder's
    lock): a store moved aside by a rebuild that was killed before the new one took its
    place is moved back; then every staging folder is removed."""
    path = Path(path)
    old = _staging(path, "old")
    if not path.exists() and (old / ".zmetadata").is_file():
        old.rename(path)  # complete: the rebuild moves it aside only once .new is whole
    for kind in ("partial", "new", "old"):
        if _staging(path, kind).is_dir():
            shutil.rmtree(_staging(path, kind))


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
        sweep (cells already stored are kept); rebuilt keeping every stored cell if the
        axes only gained values (see the module's docstring).

        Raises
        ------
        ConfigError
            The store holds another sweep (other scenario, plant, steps, seeds, design or
            axes), or cells the new axis values no longer reach, and ``force`` is False;
            or it is damaged (:func:`~.integrity.check_store`).
        """
        store = cls(path, spec)
        path = store.path
        recover(path)
        if path.exists() and force:
            shutil.rmtree(path)
        if not path.exists():
            store._create(path)
            return store
        check_store(path, "--force")
        old = store._read_spec(path)
        mine = spec.describe()
        if _keyed(old["base"]) != _keyed(mine["base"]) or \
                [a["name"] for a in old["axes"]] != [a["name"] for a in mine["axes"]] or \
                [(a["kind"], a["scale"]) for a in old["axes"]] != \
                [(a["kind"], a["scale"]) for a in mine["axes"]]:
            raise ConfigError(f"{path} holds another sweep ({_differs(old, mine)}); give "
                              "another --out, or --force to discard its results")
        if [a["values"] for a in old["axes"]] != [a["values"] for a in mine["axes"]]:
            dropped, what = store._dropped(path, old)
            if dropped:
                raise ConfigError(f"{path} holds {dropped} stored cell(s) that the sweep's "
                                  f"axes no longer reach ({what}); rerunning would discard "
                                  "them: keep those values (adding values keeps every "
                                  "stored cell), give another --out, or --force to discard "
                                  "the store and recompute every cell")
            store._rebuild(path)
        _upgrade(path, spec)
        return store

    def _dropped(self, path: Path, old: dict) -> tuple[int, str]:
        """How many of the store's cells (as ``old`` describes it) the spec's axes no
        longer reach, and which values or samples went."""
        import zarr  # deferred: zarr: only for sweep stores

        keys = zarr.open_array(str(path / "cell_key"), mode="r")[...]
        stored = [tuple(int(i) for i in idx) for idx in np.argwhere(keys != 0)]
        axes = old["axes"]
        if old["design"] == "grid":
            now = [set(map(_hashable, a.values)) for a in self.spec.axes]
            lost = [idx for idx in stored
                    if any(_hashable(a["values"][i]) not in now[d]
                           for d, (a, i) in enumerate(zip(axes, idx, strict=True)))]
            gone = [f"{a['name']} = {_hashable(v)!r}" for d, a in enumerate(axes)
                    for v in sorted({a["values"][idx[d]] for idx in lost}, key=str)
                    if _hashable(v) not in now[d]]
            return len(lost), ", ".join(gone[:4]) + (" ..." if len(gone) > 4 else "") \
                + " no longer on the axes"
        now = set(tuple(map(_hashable, c.values())) for _, c in self.spec.cells())
        lost = [idx for idx in stored
                if tuple(_hashable(a["values"][idx[0]]) for a in axes) not in now]
        return len(lost), f"the {old['design']} design's samples changed"

    def _read_spec(self, path: Path) -> dict:
        return read_attrs(path, "--force")["spec"]

    def _create(self, path: Path) -> None:
        tmp = _staging(path, "partial")
        shutil.rmtree(tmp, ignore_errors=True)
        try:
            _create_store(tmp, self.spec)
            tmp.rename(path)
        except BaseException:  # a full disk, a Ctrl-C: no staging left behind
            shutil.rmtree(tmp, ignore_errors=True)
            raise

    def _rebuild(self, path: Path) -> None:
        """A store for the new axis values holding the old store's cells that still
        belong (same key), in place of the old one."""
        import xarray as xr  # deferred: xarray: ~0.5 s to import, only for sweeps

        with xr.open_zarr(str(path), mask_and_scale=False, chunks=None) as ds:
            old = ds.load()
        old_index = {int(k): idx for idx, k in np.ndenumerate(old["cell_key"].values) if k}
        new, gone = _staging(path, "new"), _staging(path, "old")
        shutil.rmtree(new, ignore_errors=True)
        try:
            self._fill(new, old, old_index)
            path.rename(gone)
            new.rename(path)
        except BaseException:  # the earlier store stays (or is moved back) whole
            if not path.exists() and gone.is_dir():
                gone.rename(path)
            shutil.rmtree(new, ignore_errors=True)
            raise
        shutil.rmtree(gone, ignore_errors=True)

    def _fill(self, new: Path, old, old_index: dict) -> None:
        """Store ``new`` for this spec, holding ``old``'s cells that still belong."""
        fresh = SweepStore(new, self.spec)
        _create_store(new, self.spec)
        arrays = fresh._open_arrays()
        keys = np.zeros(self.spec.shape, np.uint64)
        data = {k: np.full(self.spec.shape + (self.spec.seeds,), fill, dtype)
                for k, (dtype, fill, _) in EPISODE_VARS.items()}
        lacks = [k for k in data if k not in old]
        if lacks:  # made before 0.7.0: its cells are run again (see _upgrade)
            log.warning("mjfuzzy sweep: %s was made before mjfuzzy 0.7.0 and lacks %s; its "
                        "%d stored cell(s) are run again to add them", self.path,
                        ", ".join(lacks), len(old_index))
            old_index = {}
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

    def versions(self) -> dict:
        """The package versions the store was made with."""
        return read_attrs(self.path, "--force")["versions"]

    # ------------------------------------------------------------------ cells
    def done(self) -> set:
        """Indices of the cells stored with this spec's key."""
        import zarr  # deferred: zarr: only for sweep stores

        stored = zarr.open_array(str(self.path / "cell_key"), mode="r")[...]
        status = zarr.open_array(str(self.path / "status"), mode="r")[...]
        check_status(status, stored, self.path, "--force")  # bytes overwritten in place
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

        try:
            with xr.open_zarr(str(self.path), mask_and_scale=False, chunks=None) as ds:
                return ds.load()
        except Exception as exc:  # noqa: BLE001 - damage check_store cannot see (.zmetadata)
            text = " ".join(str(exc).split())[:200]
            raise ConfigError(f"cannot read the sweep store {self.path} "
                              f"({type(exc).__name__}: {text}); restore it from a copy, or "
                              "rerun the sweep with --force to recompute every cell") from None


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


def _hashable(v):
    """An axis value as a set member (a JSON list back as a tuple)."""
    return tuple(v) if isinstance(v, list) else v


def _differs(old: dict, new: dict) -> str:
    """What differs between two sweeps' descriptions, in a few words."""
    ob, nb = _keyed(old["base"]), _keyed(new["base"])
    keys = [k for k in sorted(set(ob) | set(nb)) if ob.get(k) != nb.get(k)]
    if keys:
        return "; ".join(f"{k}: {ob.get(k)!r} there, {nb.get(k)!r} here" for k in keys[:3])
    return (f"axes {[a['name'] for a in old['axes']]} there, "
            f"{[a['name'] for a in new['axes']]} here")

"""What a teaching set's HDF5 file may contain, checked when it is opened: nothing in it is trusted.

HDF5 can make a file read *other* files: an external link (a group or dataset in another file), external storage
(a dataset's bytes kept in any local file, ``/etc/passwd`` included) and virtual datasets (a dataset mapped onto
other files' datasets). A crafted set could then pass ``validate`` and ``teach export`` would write out the
foreign bytes, ``add``/``merge`` copy them in. Soft links can loop. So a set is refused, naming the object, when
it has anything but hard links, a dataset stored outside the file or virtual, or objects of the wrong kind,
dtype or shape where the schema (``docs/teaching_set.md``) puts its data.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from base.errors import InputError

#: Datasets of each motion group: name -> (dtype kinds allowed, number of dimensions).
_DATASETS = {"xyz": ("f", 3), "frame_index": ("iu", 1), "joint_names": ("OSU", 1)}


def _refuse(what: str, path: Path) -> InputError:
    return InputError(f"refused: {what} (a teaching set holds only its own data)", path)


def _walk(group: h5py.Group, prefix: str, path: Path, budget: list[int]) -> None:
    """Every member of ``group``, recursively: hard links only; datasets stored in this file, not virtual."""
    for name in group:
        budget[0] -= 1
        if budget[0] < 0:
            raise _refuse("more than 1,000,000 objects", path)
        where = f"{prefix}/{name}"
        link = group.get(name, getlink=True)
        if isinstance(link, h5py.ExternalLink):
            raise _refuse(f"{where} is an external link to {link.filename}:{link.path}", path)
        if isinstance(link, h5py.SoftLink):
            raise _refuse(f"{where} is a soft link to {link.path}", path)
        if not isinstance(link, h5py.HardLink):
            raise _refuse(f"{where} is a link of an unknown kind", path)
        obj = group[name]
        if isinstance(obj, h5py.Group):
            _walk(obj, where, path, budget)
        elif isinstance(obj, h5py.Dataset):
            if obj.is_virtual:
                raise _refuse(f"{where} is a virtual dataset (its data lives in other files)", path)
            if obj.id.get_create_plist().get_external_count() > 0:
                raise _refuse(f"{where} keeps its data in an external file", path)


def _scalar_attr(obj, key: str, where: str, path: Path, kinds: str):
    """A scalar attribute of a numeric kind (``kinds``: numpy kind letters), or InputError."""
    value = np.asarray(obj.attrs[key])
    if value.shape != () or value.dtype.kind not in kinds:
        raise InputError(f"{where} attribute {key!r} must be a single number, found {value.dtype} of shape "
                         f"{value.shape}", path)
    return value[()]


def _check_motion(g, where: str, path: Path) -> None:
    for key, (kinds, ndim) in _DATASETS.items():
        if key not in g:
            continue                     # read_motion names what is missing
        ds = g[key]
        if not isinstance(ds, h5py.Dataset):
            raise InputError(f"{where}/{key} is a group, expected a dataset", path)
        if ds.dtype.kind not in kinds or ds.ndim != ndim or (key == "xyz" and ds.shape[-1] != 3):
            raise InputError(f"{where}/{key} has dtype {ds.dtype} and shape {ds.shape}, which the schema does "
                             "not allow", path)
    if "quality" in g:
        q = g["quality"]
        if not isinstance(q, h5py.Group):
            raise InputError(f"{where}/quality is a dataset, expected a group of (K, J) arrays", path)
        for key in q:
            if not isinstance(q[key], h5py.Dataset) or q[key].dtype.kind not in "fiu" or q[key].ndim != 2:
                raise InputError(f"{where}/quality/{key} must be a (K, J) numeric dataset", path)
    if "fps" in g.attrs:
        fps = _scalar_attr(g, "fps", where, path, "fiu")
        if not (np.isfinite(fps) and 0 < fps < 1e6):
            raise InputError(f"{where} fps {fps} is not a frame rate", path)
    for key in ("order", "original_frames"):
        if key in g.attrs:
            _scalar_attr(g, key, where, path, "iu")


def check_structure(h5: h5py.File, path: Path) -> None:
    """Refuse a file whose objects could read other files or do not have the schema's kinds and dtypes.

    Raises:
        InputError: an external or soft link, external storage, a virtual dataset, ``/motions`` or a motion that
            is not a group, a dataset of the wrong dtype or dimensions, an fps that is not one positive number.
    """
    try:
        _walk(h5, "", path, [1_000_000])
        motions = h5["motions"]
        if not isinstance(motions, h5py.Group):
            raise InputError("/motions is a dataset, expected a group of motions", path)
        for name in motions:
            if not isinstance(motions[name], h5py.Group):
                raise InputError(f"/motions/{name} is a dataset, expected a motion group", path)
            _check_motion(motions[name], f"/motions/{name}", path)
    except (OSError, RuntimeError, TypeError, KeyError) as exc:   # what h5py raises on damaged metadata
        raise InputError(f"damaged HDF5 structure ({exc})", path) from None

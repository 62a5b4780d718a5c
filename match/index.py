"""A coarse index for large libraries: viewpoint-normalised 2D projections of every teaching frame from many
virtual views, searched by nearest neighbour; the exact batched fit then refines its candidates.

Features: for each frame and each of V viewing directions (a Fibonacci sphere), the orthographic projection of
the frame's K limb joints, centred and scaled to unit norm, stored as a complex K-vector ``f = x + i y`` (float32,
``(N * V, 2K)`` rows ``[x_1..x_K, y_1..y_K]``). A query (clicks, centred on the clicked joints and scaled the same
way, ``q``) matches a feature by ``|q^H f|``, the cosine of the angle between the shapes after the best in-plane
rotation: so a view's roll need not be enumerated, only its direction. Centring q on the clicked joints makes the
numerator blind to f's own centring; when joints are missing the stored norm is not the clicked subset's, so the
best ``4 x candidates`` are re-ranked with exact subset norms. A frame's similarity is its best view's.

Built once per teaching set and cached in a cache directory (``$XDG_CACHE_HOME/mitori/index``, else
``~/.cache/mitori/index``; never beside the set, so a read-only ``match`` writes nothing there), one file per
library content: its name is a hash of the library's content and the index parameters. The file also records a
checksum of its arrays; a missing, unreadable, stale or tampered cache is rebuilt. Deterministic: identical
libraries give bit-identical features and files.
"""

from __future__ import annotations

import hashlib
import logging
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from base.errors import InputError
from base.files import atomic_path
from base.joints import LIMB_JOINTS
from match.config import IndexConfig
from teaching.library import Library

log = logging.getLogger(__name__)

INDEX_VERSION = 2
_CHUNK_ROWS = 1 << 19        # feature rows per matrix product: bounds the temporaries (~8 MB each)
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


def view_rotations(n_views: int) -> np.ndarray:
    """``(V, 3, 3)`` cam_from_world rotations looking along V Fibonacci-sphere directions (roll arbitrary)."""
    i = np.arange(n_views) + 0.5
    z = 1 - 2 * i / n_views
    phi = i * np.pi * (3 - np.sqrt(5))
    r = np.sqrt(1 - z ** 2)
    forward = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    helper = np.where(np.abs(forward[:, 2:]) < 0.9, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    right = np.cross(forward, helper)
    right /= np.linalg.norm(right, axis=1, keepdims=True)
    return np.stack([right, np.cross(forward, right), forward], axis=1)


def _features(xyz: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """``(N, K, 3)`` joints, ``(V, 3, 3)`` views -> ``(N, V, 2K)`` float32 unit-norm centred projections."""
    xyz_c = xyz - xyz.mean(axis=1, keepdims=True)
    proj = np.einsum("nkj,vcj->nvck", xyz_c, rotations[:, :2])                    # (N, V, 2, K)
    norm = np.sqrt((proj ** 2).sum(axis=(2, 3), keepdims=True))
    proj = np.where(norm > 0, proj / np.where(norm > 0, norm, 1.0), 0.0)
    return proj.reshape(len(xyz), len(rotations), -1).astype(np.float32)


@dataclass(frozen=True, eq=False)
class CoarseIndex:
    """Features of every library frame from V virtual views.

    Attributes:
        joint_names: ``(K,)`` the limb joints the features use (library order of :data:`LIMB_JOINTS`).
        rotations: ``(V, 3, 3)`` the virtual views.
        features: ``(N * V, 2K)`` float32, frame-major (rows ``n * V + v``).
        valid: ``(N,)`` frames whose joints are all finite (others are never proposed).
        key: hex hash of the library content and index parameters the features were built from.
    """

    joint_names: tuple[str, ...]
    rotations: np.ndarray
    features: np.ndarray
    valid: np.ndarray
    key: str

    @property
    def n_frames(self) -> int:
        return len(self.valid)

    @property
    def nbytes(self) -> int:
        return self.features.nbytes

    @classmethod
    def build(cls, library: Library, n_views: int | None = None) -> "CoarseIndex":
        """Project every frame of ``library`` from ``n_views`` directions (None: ``[match.index] views``), in
        chunks of frames."""
        n_views = IndexConfig.default("views") if n_views is None else n_views
        joints = tuple(j for j in LIMB_JOINTS if j in library.joint_names)
        if len(joints) < 3:
            raise InputError(f"teaching set has only {list(joints)} of the limb joints; an index needs 3")
        xyz = library.xyz[:, [library.joint_names.index(j) for j in joints]]
        valid = np.isfinite(xyz).all(axis=(1, 2))
        xyz = np.where(valid[:, None, None], xyz, 0.0)
        rotations = view_rotations(n_views)
        step = max(1, _CHUNK_ROWS // n_views)
        feats = np.concatenate([_features(xyz[a:a + step], rotations) for a in range(0, len(xyz), step)]
                               or [np.zeros((0, n_views, 2 * len(joints)), np.float32)])
        log.info("built a coarse index: %d frames x %d views (%.0f MB)", len(xyz), n_views, feats.nbytes / 1e6)
        return cls(joints, rotations, feats.reshape(-1, 2 * len(joints)), valid, library_key(library, n_views))

    def _query_vectors(self, joints, xy) -> tuple[np.ndarray, np.ndarray]:
        """``(2K, 2)`` real/imaginary query columns for clicks ``xy (k, 2)`` of ``joints``, and the joint mask."""
        k = len(self.joint_names)
        cols = np.array([self.joint_names.index(j) for j in joints])
        q = xy - xy.mean(0)
        q = q / max(np.sqrt((q ** 2).sum()), 1e-12)
        qa, qb = np.zeros(2 * k), np.zeros(2 * k)
        qa[cols], qa[k + cols] = q[:, 0], q[:, 1]
        qb[cols], qb[k + cols] = -q[:, 1], q[:, 0]
        mask = np.zeros(k, bool)
        mask[cols] = True
        return np.stack([qa, qb], axis=1).astype(np.float32), mask

    def similarity(self, queries) -> np.ndarray:
        """``(R, N)`` best-view similarity in [0, 1] of every frame to each of R clicked sets.

        Args:
            queries: R pairs ``(joint names (k,), xy (k, 2) px)``, all scored in one pass over the features.

        Exact when every index joint is clicked; otherwise normalised by the full joint set (see module doc).
        """
        Q = np.concatenate([self._query_vectors(j, xy)[0] for j, xy in queries], axis=1)      # (2K, 2R)
        v, r = len(self.rotations), len(queries)
        out = np.empty((r, self.n_frames), np.float32)
        step = max(1, _CHUNK_ROWS // v) * v
        for a in range(0, len(self.features), step):
            prod = (self.features[a:a + step] @ Q).T                                       # (2R, rows)
            for i in range(r):                  # per reading: contiguous reductions, far faster than strided
                sq = prod[2 * i] ** 2 + prod[2 * i + 1] ** 2
                out[i, a // v:(a + len(sq)) // v] = sq.reshape(-1, v).max(axis=1)
        return np.where(self.valid, np.sqrt(out), -1.0)

    def _exact(self, rows: np.ndarray, joints, xy) -> np.ndarray:
        """``(len(rows),)`` similarity with the norms of the clicked subset (centred on it)."""
        Q, mask = self._query_vectors(joints, xy)
        v, k = len(self.rotations), len(self.joint_names)
        f = self.features.reshape(self.n_frames, v, 2 * k)[rows]                     # (R, V, 2K) float32
        sx, sy = f[..., :k][..., mask], f[..., k:][..., mask]
        m = mask.sum()
        norm2 = (sx ** 2).sum(-1) - sx.sum(-1) ** 2 / m + (sy ** 2).sum(-1) - sy.sum(-1) ** 2 / m
        prod = f @ Q
        sim2 = (prod ** 2).sum(-1) / np.where(norm2 > 1e-12, norm2, np.inf)
        return np.where(self.valid[rows], np.sqrt(sim2.max(axis=1)), -1.0)

    def candidates(self, targets, n: int, sims: np.ndarray | None = None) -> np.ndarray:
        """The ``n`` rows most similar to each fit reading (``match.residuals.Targets``), united, sorted; with
        missing joints the best ``4 n`` are re-ranked with the clicked subset's exact norms. ``sims``: the
        readings' :meth:`similarity` when already computed."""
        queries = [(t.joint_names, t.xy) for t in targets]
        sims = self.similarity(queries) if sims is None else sims
        out = []
        for (joints, xy), sim in zip(queries, sims):
            exact = set(joints) >= set(self.joint_names)
            rows = _top(sim, n if exact else 4 * n)
            out.append(rows if exact else rows[_top(self._exact(rows, joints, xy), n)])
        return np.unique(np.concatenate(out))


    def propose(self, targets, conf, fit=None) -> list[np.ndarray]:
        """Per reading, its ``conf.index.candidates`` most similar rows (:meth:`candidates`), from one similarity
        pass; ``fit`` is unused (the interface of :meth:`match.shortlist.Shortlist.propose`)."""
        sims = self.similarity([(t.joint_names, t.xy) for t in targets])
        return [self.candidates((t,), conf.index.candidates, sims[r:r + 1]) for r, t in enumerate(targets)]


def _top(score: np.ndarray, n: int) -> np.ndarray:
    """Indices of the ``n`` highest scores, best first, ties broken by index (deterministic)."""
    n = min(n, len(score))
    if n <= 0:
        return np.zeros(0, int)
    part = np.argpartition(-score, n - 1)[:n] if n < len(score) else np.arange(len(score))
    return part[np.lexsort((part, -score[part]))]


def library_key(library: Library, n_views: int) -> str:
    """Hex SHA-256 of the library's joints, names and frame map and the index parameters."""
    digest = hashlib.sha256(f"mitori.index v{INDEX_VERSION} views={n_views}".encode())
    for arr in (library.xyz, library.motion_index, library.frame_index):
        digest.update(np.ascontiguousarray(arr).tobytes())
    digest.update("\n".join(library.joint_names + library.motion_names).encode())
    return digest.hexdigest()


def cache_dir() -> Path:
    """``$XDG_CACHE_HOME/mitori/index``, else ``~/.cache/mitori/index`` (not created here)."""
    root = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(root) / "mitori" / "index"


def cache_path(key: str, directory: str | os.PathLike | None = None) -> Path:
    """``<directory>/<key[:32]>.npz``: the cache file of the index whose :func:`library_key` is ``key``
    (``directory`` None: :func:`cache_dir`)."""
    return Path(cache_dir() if directory is None else directory) / f"{key[:32]}.npz"


def _checksum(arrays: dict) -> str:
    """Hex BLAKE2b of the index's arrays (a tampered or truncated cache is detected on load)."""
    digest = hashlib.blake2b(digest_size=16)
    for name in ("key", "joint_names", "rotations", "features", "valid"):
        digest.update(name.encode())
        digest.update(np.ascontiguousarray(arrays[name]).tobytes())
    return digest.hexdigest()


def save_index(index: CoarseIndex, path: str | os.PathLike) -> None:
    """Write ``index`` as an ``.npz`` atomically, with fixed zip timestamps (bit-identical files)."""
    arrays = {"key": np.array(index.key), "joint_names": np.array(index.joint_names),
              "rotations": index.rotations, "features": index.features, "valid": index.valid}
    arrays["checksum"] = np.array(_checksum(arrays))
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
        for name, arr in arrays.items():
            with zf.open(zipfile.ZipInfo(f"{name}.npy", _ZIP_TIME), "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.asarray(arr, order="C"), allow_pickle=False)


def load_index(path: str | os.PathLike, key: str) -> CoarseIndex | None:
    """The cached index at ``path`` if it is readable, intact (its checksum) and built from ``key``; None otherwise
    (logged)."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"]) != key:
                log.info("%s is stale (the teaching set or index parameters changed); rebuilding", path)
                return None
            arrays = {name: z[name] for name in ("key", "joint_names", "rotations", "features", "valid")}
            if str(z["checksum"]) != _checksum(arrays):
                log.warning("%s does not match its checksum (modified or damaged); rebuilding", path)
                return None
            return CoarseIndex(tuple(str(j) for j in arrays["joint_names"]), arrays["rotations"],
                               arrays["features"], arrays["valid"], key)
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        log.warning("%s is unreadable (%s); rebuilding", path, exc)
        return None


def load_or_build(library: Library, n_views: int | None = None, cache: str | os.PathLike | None = None
                  ) -> CoarseIndex:
    """The index of ``library``: from the cache directory ``cache`` when its file there is valid and current, else
    built (and written there, as :func:`cache_path`); ``cache`` None: neither read nor written.

    A cache that cannot be written (a read-only directory) is logged and skipped.
    """
    n_views = IndexConfig.default("views") if n_views is None else n_views
    key = library_key(library, n_views)
    cache = None if cache is None else cache_path(key, cache)
    if cache is not None:
        found = load_index(cache, key)
        if found is not None and found.features.shape == (len(library) * n_views, 2 * len(found.joint_names)):
            return found
    index = CoarseIndex.build(library, n_views)
    if cache is not None:
        try:
            save_index(index, cache)
        except OSError as exc:
            log.warning("could not cache the coarse index at %s: %s", cache, exc)
    return index

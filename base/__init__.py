"""The base layer: what every stage may import, holding no stage logic.

Here live the vocabulary and the plumbing that capture, triangulate, teaching, match and the application share:
named errors with their exit codes (:mod:`base.errors`), the config base class (:mod:`base.config`), atomic file
writing and hashing (:mod:`base.files`, :mod:`base.npz`), array contracts (:mod:`base.arrays`), pose algebra
(:mod:`base.poses`), robust losses (:mod:`base.losses`) and the joint vocabulary (:mod:`base.joints`). What may
not live here: anything that knows about a stage's data (cameras, boards, tracks, motions, teaching sets,
clicks), anything that reads or writes a stage's file format, and any heavy or fragile library (OpenCV, h5py,
matplotlib, pycolmap); a module here imports only the standard library, numpy, scipy.spatial, pydantic and other
base modules. This package's ``__init__`` imports nothing, so importing one base module costs only that module.
"""

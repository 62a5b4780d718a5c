"""The C kernel of the default triangulation (triangulate/_kernels.c); everything else is in pyproject.toml.

The kernel is optional: where it cannot be compiled (no C compiler or Python headers) pip still installs mitori,
and triangulate/kernels.py runs the numpy kernels instead, with the same results, slower.
"""

import sys

from setuptools import Extension, setup

# -O3 vectorises the kernel's block loops; no fused multiply-add and no fast-math, so that every build and every
# CPU (AVX2 or not: target_clones in the source) rounds the same way, and outputs are the same bit for bit.
FLAGS = [] if sys.platform == "win32" else ["-O3", "-std=c11", "-fno-math-errno", "-fno-trapping-math",
                                             "-ffp-contract=off"]

setup(ext_modules=[Extension("triangulate._kernels", ["triangulate/_kernels.c"], optional=True,
                             extra_compile_args=FLAGS)])

"""The C kernel of the default triangulation (triangulate/_kernels.c); everything else is in pyproject.toml.

The kernel is optional: where it cannot be compiled (no C compiler or Python headers) pip still installs mitori,
and triangulate/kernels.py runs the numpy kernels instead, with the same results, slower.
"""

from setuptools import Extension, setup

setup(ext_modules=[Extension(
    "triangulate._kernels", ["triangulate/_kernels.c"], optional=True,
    # -O3 vectorises the kernel's block loops; no fused multiply-add and no fast-math, so that every build and
    # every CPU (AVX2 or not, see target_clones in the source) rounds the same way: outputs are the same bit for bit.
    extra_compile_args=["-O3", "-fno-math-errno", "-fno-trapping-math", "-ffp-contract=off", "-std=c11"],
)])

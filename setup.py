"""Build of the one compiled part, the native warp kernel (everything else is in pyproject.toml).

``fwstab.warp._kernel`` (src/fwstab/warp/_kernel.c, plain C against the CPython API, no other dependency) is
compiled by ``pip install``; it is optional: without a C compiler the install still succeeds (pip prints the
compiler error) and ``python -m fwstab.stabilize`` says it uses the slower OpenCV warp (``warp.kernel``).
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "fwstab.warp._kernel",
            ["src/fwstab/warp/_kernel.c"],
            # -fno-math-errno: lrintf inlined; -ffp-contract=off: the SIMD and scalar paths round alike
            extra_compile_args=["-O3", "-fno-math-errno", "-ffp-contract=off"],
            optional=True,
        )
    ]
)

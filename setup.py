"""Build of the compiled closure kernels, lkm_pin/_kernel.cpp (the rest is in pyproject.toml).

The kernels use Pinocchio's C++ headers, header-only, from the same ``pin``
wheel the package runs with (plus Eigen's, from ``cmeel-eigen``), both build
requirements. The extension is optional: without a C++17 compiler the
package installs and runs on its Python implementation
(``lkm_pin.kernel.enabled()`` then says so).
"""

from __future__ import annotations

import sys
from pathlib import Path

from setuptools import Extension, setup


def _include(marker: str) -> str:
    """The cmeel include directory (in the build environment) that holds marker."""
    for entry in sys.path:
        include = Path(entry) / "cmeel.prefix" / "include"
        if (include / marker).is_file():
            return str(include)
    raise RuntimeError(f"no cmeel.prefix/include/{marker} on sys.path (build requirement missing)")


def _extensions() -> list[Extension]:
    try:
        includes = [_include("pinocchio/config.hpp"), _include("eigen3/Eigen/Core") + "/eigen3"]
    except RuntimeError as error:  # e.g. an sdist built without the requirements
        print(f"lkm-pin: not building the compiled kernels: {error}", file=sys.stderr)
        return []
    return [
        Extension(
            "lkm_pin._kernel",
            sources=["lkm_pin/_kernel.cpp"],
            include_dirs=includes,
            language="c++",
            optional=True,
            extra_compile_args=[
                "-std=c++17",
                "-O3",
                "-g0",
                "-DNDEBUG",
                "-fvisibility=hidden",
                # Pinocchio's joint variant has more types than Boost.MPL's default limit.
                "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
                "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
                "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
            ],
        )
    ]


setup(ext_modules=_extensions())

"""warpvofdp: direct numerical simulation of gas-liquid-solid flows.

Combined Volume-of-Fluid and Discrete-Particle model of Deen, van Sint
Annaland & Kuipers, with every hot loop an NVIDIA Warp kernel.  Host side
lives here; device code in :mod:`warpvofdp.kernels`.
"""
import importlib.util as _ilu
import pathlib as _pathlib
import sys as _sys

__version__ = "0.1.0"


def _source_tree_kernels() -> None:
    """Bind ``warpvofdp.kernels`` to the checkout's top-level ``kernels/``.

    Installed, ``kernels/`` *is* ``warpvofdp/kernels`` (pyproject's
    package-dir mapping).  Run from a source checkout (``python -m warpvofdp``
    in the repository root puts the root first on sys.path), this package is
    imported from ``./warpvofdp`` and its kernels sit beside it.
    """
    here = _pathlib.Path(__file__).resolve().parent
    if (here / "kernels" / "__init__.py").is_file() or "warpvofdp.kernels" in _sys.modules:
        return
    src = here.parent / "kernels" / "__init__.py"
    if not src.is_file():
        return
    spec = _ilu.spec_from_file_location("warpvofdp.kernels", src, submodule_search_locations=[str(src.parent)])
    module = _ilu.module_from_spec(spec)
    _sys.modules["warpvofdp.kernels"] = module
    spec.loader.exec_module(module)
    globals()["kernels"] = module


_source_tree_kernels()

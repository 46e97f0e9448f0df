"""Device code of warpvofdp: ``@wp.kernel`` / ``@wp.func`` only, no host logic.

Installed as :mod:`warpvofdp.kernels`.  Kernels are built by cached factories
(``functools.cache``) keyed on the floating-point type and on the physics a
scene needs, so unused terms are compiled out (``wp.static``) rather than
branched around, and each variant is its own Warp module (``module="unique"``)
so building one never recompiles another.  Index conventions: see
:mod:`warpvofdp.grid`.
"""

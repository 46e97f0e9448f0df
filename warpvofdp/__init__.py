"""warpvofdp: direct numerical simulation of gas-liquid-solid flows.

Combined Volume-of-Fluid and Discrete-Particle model of Deen, van Sint
Annaland & Kuipers, with every hot loop an NVIDIA Warp kernel.  Host side
lives here; device code in :mod:`warpvofdp.kernels`.
"""
__version__ = "0.1.0"

"""fe_frog: a FEniCSx code for the thermo-mechanical frog-slider (Awrejcewicz & Pyr'yev).

The top-level package imports nothing heavy: :mod:`fe_frog.parameters`,
:mod:`fe_frog.friction`, :mod:`fe_frog.stability` and the reduced models run without
DOLFINx. The finite-element parts import DOLFINx through :mod:`fe_frog._dolfinx`,
which loads ``dolfinx_solver`` first, as the wheel requires.
"""

__version__ = "0.1.0"
__all__ = ["__version__"]

"""The model hierarchy behind one interface (:class:`~fe_frog.engine.coupler.Thermal`).

============  =========================================  ===============================
model         heat and pressure                          valid for
============  =========================================  ===============================
``lumped``    θ uniform: θ̄' = q − Bi θ̄, p = θ̄           Bi ≪ 1 and slow dynamics
``modal``     M Robin eigenmodes cos(μ_m x), eq. (28),    everywhere (converges in M)
              + static correction; p from eq. (9)
``fe``        1-D Lagrange FE (DOLFINx), p from the       everywhere (converges in h, dt)
              reaction or eq. (9)
============  =========================================  ===============================

Every model runs on the same :class:`~fe_frog.engine.coupler.Coupler`, so each gets both
friction modes, both drives, every time scheme, events, adaptivity and checkpoints.
For the reduced models (events and adaptivity included) and fixed-step runs of the FE
model the loop is compiled (``engine``, see :mod:`fe_frog.models.compiled`; for ``fe`` on
DOLFINx's banded operators, :mod:`fe_frog.models.fe.banded`) where the scene allows it and the loop
can be built (a C compiler).
The reduced models (and this module) import no DOLFINx; the FE model is imported
only when asked for.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # imported where used: the scene imports models.capabilities
    from fe_frog.config.scene import Scene
    from fe_frog.engine.coupler import Coupler, Thermal

__all__ = ["MODELS", "REDUCED", "make_coupler", "make_thermal"]

#: Every model name (``auto`` in a scene means: let the planner choose).
MODELS = ("fe", "modal", "lumped")
#: Models that need no DOLFINx.
REDUCED = ("modal", "lumped")


def make_thermal(comm, scene: Scene) -> Thermal:
    """The heat/pressure backend of a reduced model (``scene["model"]`` in :data:`REDUCED`)."""
    name = scene["model"]
    if name == "modal":
        from fe_frog.models.modal import ModalThermal

        return ModalThermal(comm, scene)
    if name == "lumped":
        from fe_frog.models.lumped import LumpedThermal

        return LumpedThermal(comm, scene)
    raise ValueError(f"model {name!r} is not a reduced model; reduced models: {REDUCED}")


def make_coupler(comm, scene: Scene, *, setups=None) -> Coupler:
    """The coupled model of a scene: the FE model (DOLFINx) or a reduced one (NumPy).

    The engine is chosen collectively
    (:func:`~fe_frog.config.capabilities.choose_engine`): every rank of ``comm`` gets the
    same one, or every rank raises the same :class:`~fe_frog.core.parameters.ParameterError`.
    ``setups``: a :class:`fe_frog.models.fe.banded.Setups` that the compiled FE model
    takes its set-up from (runs of many scenes); the other models build their own.
    """
    from fe_frog.config.capabilities import choose_engine
    from fe_frog.engine.coupler import Coupler

    if scene["model"] == "fe":  # the compiled loop on DOLFINx's banded operators, or PETSc
        engine, why = choose_engine(comm, scene.values)
        if engine == "compiled":
            from fe_frog.models.fe.banded import CompiledFrogSlider1D, too_large_to_replicate

            big = too_large_to_replicate(comm, scene.values)
            if not big:
                return CompiledFrogSlider1D(comm, scene, setups=setups)
            why = [big]
        from fe_frog.models.fe.problem import FrogSlider1D

        model = FrogSlider1D(comm, scene)
        model.engine_why = why
        return model

    if scene["model"] not in REDUCED:
        return Coupler(comm, scene, make_thermal(comm, scene))  # make_thermal says why not
    engine, why = choose_engine(comm, scene.values)
    if engine == "compiled":
        from fe_frog.models.compiled import CompiledCoupler

        return CompiledCoupler(comm, scene, make_thermal(comm, scene))
    model = Coupler(comm, scene, make_thermal(comm, scene))
    model.engine_why = why
    return model

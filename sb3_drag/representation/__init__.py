"""The learned representation: β-VAE, delayed encoder and the RIG / Skew-Fit / DRAG sample weightings.

- :mod:`~sb3_drag.representation.vae`: the conv β-VAE and the uint8 frame conversion;
- :mod:`~sb3_drag.representation.weighting`: log p(x) estimate, closed-form and DRAG weights (Eqs. 1-5);
- :mod:`~sb3_drag.representation.dro`: DRAG's adversarial weighter for any per-sample loss;
- :mod:`~sb3_drag.representation.methods`: one :class:`Weighting` class per method and their registry;
- :mod:`~sb3_drag.representation.clipped_skewfit`: a fourth method, Skew-Fit with capped weights, registered
  as ``"skewfit_clipped"`` through the public registry;
- :mod:`~sb3_drag.representation.config`: :class:`RepresentationConfig`;
- :mod:`~sb3_drag.representation.representation`: :class:`Representation` (Algorithm 1 phase, EMA, save/load).
"""

from sb3_drag.representation.config import RepresentationConfig
from sb3_drag.representation.dro import AdversarialWeighter
from sb3_drag.representation.methods import Weighting, methods, register_weighting, unregister_weighting
from sb3_drag.representation.representation import PhaseInterrupted, Representation

from sb3_drag.representation import clipped_skewfit  # noqa: F401, E402  (registers "skewfit_clipped")

__all__ = [
    "AdversarialWeighter",
    "PhaseInterrupted",
    "Representation",
    "RepresentationConfig",
    "Weighting",
    "methods",
    "register_weighting",
    "unregister_weighting",
]

"""The learned representation: β-VAE, delayed encoder and the RIG / Skew-Fit / DRAG sample weightings.

- :mod:`~sb3_drag.representation.vae`: the conv β-VAE and the uint8 frame conversion;
- :mod:`~sb3_drag.representation.weighting`: log p(x) estimate, closed-form and DRAG weights (Eqs. 1-5);
- :mod:`~sb3_drag.representation.config`: :class:`RepresentationConfig`;
- :mod:`~sb3_drag.representation.representation`: :class:`Representation` (Algorithm 1 phase, EMA, save/load).
"""

from sb3_drag.representation.config import METHODS, RepresentationConfig
from sb3_drag.representation.representation import PhaseInterrupted, Representation

__all__ = ["METHODS", "PhaseInterrupted", "Representation", "RepresentationConfig"]

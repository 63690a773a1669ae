"""Flight control: the cascaded PID (``cascade.py``) and the rotor mixer (``mixer.py``)."""

from .cascade import CascadedPID, Gains, Reference
from .mixer import Mixer

__all__ = ["CascadedPID", "Gains", "Mixer", "Reference"]

"""DSP role: PI, fuzzy-PID and fractional-order fuzzy-PID force control of the redundant axis 6, Oustaloup filters, and the dsp node.

Numerical core (no ROS imports): :class:`ForceController` and its subclasses
:class:`PIForceController`, :class:`FuzzyPIDForceController`,
:class:`FOFPIDForceController`, built by :func:`make_force_controller` from
``config/force_controllers.yaml``; fractional operators in :mod:`.oustaloup`;
the fuzzy map and its precomputed surface in :mod:`.fuzzy`.
"""

from .base import ForceController
from .factory import controller_parameters, make_force_controller
from .fofpid import FOFPIDForceController
from .fuzzy_pid import FuzzyPIDForceController
from .pi import PIForceController

__all__ = ["ForceController", "PIForceController", "FuzzyPIDForceController", "FOFPIDForceController",
           "make_force_controller", "controller_parameters"]

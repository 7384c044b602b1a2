"""droopstop: articulated rotor blade / droop-stop impact dynamics (Keller 1997).

Physics only: importable and testable without pythonfmu.  SI units throughout; imperial thesis
values are converted in :mod:`droopstop.units`.
"""

from .blade import Blade, PointMass, SpanTable
from .modal import ModalBasis, mac, modes, nondimensional_frequency
from .model import BladeModel, Condition

__version__ = "0.1.0"

__all__ = [
    "Blade",
    "BladeModel",
    "Condition",
    "ModalBasis",
    "PointMass",
    "SpanTable",
    "mac",
    "modes",
    "nondimensional_frequency",
]

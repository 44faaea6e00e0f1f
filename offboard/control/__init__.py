"""The paper's controller as pure math: no sockets, clocks or files."""

from .controller import Diagnostics, Limits, LyapunovController
from .gains import PAPER_GAINS, Gains, LqrGains, lqr_gains
from .stability import StabilityReport, stability_conditions
from .types import Command, Reference, State

__all__ = [
    "PAPER_GAINS",
    "Command",
    "Diagnostics",
    "Gains",
    "Limits",
    "LqrGains",
    "LyapunovController",
    "Reference",
    "StabilityReport",
    "State",
    "lqr_gains",
    "stability_conditions",
]

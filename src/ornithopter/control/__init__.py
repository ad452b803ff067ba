"""Joint references and control laws for the underactuated vehicle."""

from .laws import CONTROLLERS, ComputedTorque, PartialFeedbackLinearization, PrescribedMotion, make_controller
from .references import JointReference, flapping_reference

__all__ = [
    "CONTROLLERS",
    "ComputedTorque",
    "PartialFeedbackLinearization",
    "PrescribedMotion",
    "make_controller",
    "JointReference",
    "flapping_reference",
]

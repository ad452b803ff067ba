"""Joint references and control laws for the underactuated vehicle."""

from .laws import CONTROLLERS, ComputedTorque, PartialFeedbackLinearization, PrescribedMotion, make_controller
from .references import JointReference, flapping_reference
from .adaptive import AdaptiveJointControl, FixedEstimateLaw, slotine_li_regressor

__all__ = ["AdaptiveJointControl", "ComputedTorque", "PartialFeedbackLinearization", "PrescribedMotion",
           "make_controller", "JointReference", "flapping_reference"]

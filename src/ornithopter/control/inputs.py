"""The control inputs a linear model or the autopilot may command: names, kinds and defaults.

>>> INPUTS["tail_pitch"], DEFAULT_AUTOPILOT_INPUTS
(('joint', 'theta13'), ('tail_pitch', 'tail_roll', 'stroke_amplitude'))
"""

from __future__ import annotations

__all__: list[str] = []

#: Input names, their kind and (for joint commands) the joint they command; ``joint:<name>`` names any held joint.
INPUTS = {
    "tail_pitch": ("joint", "theta13"),
    "tail_roll": ("joint", "theta23"),
    "stroke_amplitude": ("amplitude", None),
    "stroke_bias": ("bias", None),
    "stroke_frequency": ("frequency", None),
}

#: Inputs the autopilot uses by default.
DEFAULT_AUTOPILOT_INPUTS = ("tail_pitch", "tail_roll", "stroke_amplitude")

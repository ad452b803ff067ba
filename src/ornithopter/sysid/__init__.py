"""System identification from flight logs (Morelli & Klein, *Aircraft System Identification*, 2016).

- :mod:`.log`: flight logs read from CSV with the columns of ``trajectory.csv``;
- :mod:`.equation_error`: the canonical form inverted on the measured states,
  least squares on the generalized aerodynamic force;
- :mod:`.output_error`: maximum likelihood by simulating the model against the log
  (multiple shooting, or the periodic mode on the phase-averaged stroke), with
  Cramér–Rao bounds corrected for coloured residuals;
- :mod:`.compare`: run metrics side by side with reference (flight-test) metrics;
- :mod:`.metrics_fit`: parameters fitted so that the re-trimmed orbit (periodic in
  the aerodynamic lag states too) matches reference summary metrics;
- :mod:`.bounds`: the physical parameter bounds the optimisers respect.

The inertial-parameter regressor is :mod:`ornithopter.dynamics.regressor`.
"""

from .log import FlightLog, log_columns, noise_estimate, read_log

__all__ = ["FlightLog", "read_log"]

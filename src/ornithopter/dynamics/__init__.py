"""Equations of motion M(p) v̇ + C(p, v) v + E(p) = τ of a floating-base tree."""

"""ISO 8608's road classes, apart from the profiles so that listing them (the CLI's help) costs no numpy."""

from __future__ import annotations

#: ISO 8608 reference spatial frequency n0 [cycles/m].
ISO8608_N0 = 0.1
#: ISO 8608 class -> G_d(n0) [m^3], the geometric mean of each class (C = 256e-6, x4 per class).
ISO8608_GD_N0: dict[str, float] = {c: 16e-6 * 4.0**i for i, c in enumerate("ABCDEFGH")}

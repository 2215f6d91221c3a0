"""drake_slip: recoverability of a two-mass LIPM walker under foot slip, as Drake systems.

The closed forms live in `drake_slip.analysis` (pure numpy); the hybrid Drake model in
`drake_slip.systems`, wired by `drake_slip.diagram`; named scenarios in `drake_slip.scenarios`.
"""

from drake_slip.labels import Mode, Region
from drake_slip.params import Terrain, WalkerParams

__all__ = ["Mode", "Region", "Terrain", "WalkerParams"]
__version__ = "0.1.0"

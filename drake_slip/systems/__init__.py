"""The Drake systems of drake_slip, one LeafSystem per file."""

from drake_slip.systems.classifier import RegionClassifier
from drake_slip.systems.controller import RecoveryController
from drake_slip.systems.gait import PeriodicGait
from drake_slip.systems.plant import TwoMassLipmPlant

__all__ = ["PeriodicGait", "RecoveryController", "RegionClassifier", "TwoMassLipmPlant"]

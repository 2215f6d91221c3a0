"""The two-mass walker as a rigid-body Drake MultibodyPlant whose foot slips under Drake's contact model.

"Does the LIPM's verdict hold for a rigid-body walker?" The project's unchanged controllers close
the loop through adapters that read the multibody state as the LIPM's and estimate the contact mode
from the foot's motion, as a robot would.

Stage one, the walker on one foot (no steps): `walker` (the plant), `height_and_ankle` (the
low-level controller), `adapter` (state and mode estimate), `events` (slip events from the foot's
motion), `builder` (the wiring and `run_multibody`), `crosscheck` (the LIPM against it, standing).

Stage two, two feet and physical steps: `biped` (the plant: a body and two feet, legs as forces),
`stance` (the stance foot from the contact forces), `stance_leg` (stage one's law on it), `swing`
(the swing foot, planned and set down where a step lands), `steps` (events from the contact
state), `biped_builder` (the wiring, `add_biped_walker` and `run_biped`), `walking_crosscheck`
(the LIPM's closed form, simulation and oracle against it, walking).
"""

from drake_slip.multibody.adapter import LipmStateAdapter, ModeThresholds
from drake_slip.multibody.biped import BipedPlant, add_biped_plant
from drake_slip.multibody.biped_builder import (
    BipedHandles,
    add_biped_walker,
    build_biped_walker,
    make_biped_simulator,
    run_biped,
)
from drake_slip.multibody.builder import (
    MultibodyHandles,
    build_multibody_walker,
    make_multibody_simulator,
    run_multibody,
)
from drake_slip.multibody.height_and_ankle import HeightAndAnkleController, HeightGains
from drake_slip.multibody.stance import StanceAdapter
from drake_slip.multibody.stance_leg import StanceLegController
from drake_slip.multibody.swing import SwingFootController, SwingSettings
from drake_slip.multibody.walker import ContactSettings, WalkerPlant, add_walker_plant

__all__ = [
    "BipedHandles",
    "BipedPlant",
    "ContactSettings",
    "HeightAndAnkleController",
    "HeightGains",
    "LipmStateAdapter",
    "ModeThresholds",
    "MultibodyHandles",
    "StanceAdapter",
    "StanceLegController",
    "SwingFootController",
    "SwingSettings",
    "WalkerPlant",
    "add_biped_plant",
    "add_biped_walker",
    "add_walker_plant",
    "build_biped_walker",
    "build_multibody_walker",
    "make_biped_simulator",
    "make_multibody_simulator",
    "run_biped",
    "run_multibody",
]

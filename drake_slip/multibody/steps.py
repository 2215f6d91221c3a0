"""The biped's hybrid events, read from its logs: steps from the stance passing between the feet
(Drake's contact, `stance.StanceAdapter`), slides from the stance foot's motion (`events`).

Timing. A logger samples the diagram after each plant step: the sample at t_k holds the plant
state x_k and the adapter's memory as its update at t_(k-1) left it. The adapter passes the stance
at t_j, the first sample whose state x_j has the swing foot in contact (above
`stance.TOUCHDOWN_FORCE`), and the plant's step from x_j already loads the new foot; that stance
is logged at t_(j+1). `stance_in_force` shifts the log back by one sample, so that a step's time is
t_j, the state in which Drake first reported the touchdown, and every logged state is read on the
foot the plant stood on from it.

A step's record holds the same state before and after (x_c continuous) read on the old and on the
new foot, and the two feet's contact modes then (sliding if faster than the contact model's
sliding speed). A slide that a step interrupts has no SLIP_END (as in the LIPM, whose step resets
the mode); a new foot that starts to slide after it lands has a SLIP_ONSET; one that lands sliding
(the "paper" step model) has none, as in the LIPM.
"""

from __future__ import annotations

import numpy as np

from drake_slip.hybrid import EventKind, EventRecord, WalkerState
from drake_slip.labels import Mode
from drake_slip.multibody.events import slip_records
from drake_slip.multibody.swing import RECOVERY


def stance_in_force(stance_log: np.ndarray) -> np.ndarray:
    """The stance foot the plant's step from each logged sample used (0/1 ints, 1-d): the logged
    stance one sample later (the last one kept)."""
    s = np.asarray(stance_log, dtype=float).reshape(-1).round().astype(int)
    return np.concatenate([s[1:], s[-1:]]) if s.size else s


def mode_of(x_f_dot: float, sliding_speed: float) -> Mode:
    """The contact mode of a foot moving at x_f_dot [m/s]: sliding above the sliding speed."""
    if x_f_dot > sliding_speed:
        return Mode.SLIP_FORWARD
    if x_f_dot < -sliding_speed:
        return Mode.SLIP_BACKWARD
    return Mode.STICK


def segments(stance: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) sample ranges of constant stance."""
    if not stance.size:
        return []
    cuts = [0, *(np.nonzero(np.diff(stance))[0] + 1).tolist(), stance.size]
    return list(zip(cuts[:-1], cuts[1:], strict=True))


def biped_records(
    times: np.ndarray,
    states: np.ndarray,
    other_feet: np.ndarray,
    stance: np.ndarray,
    plan_kinds: np.ndarray,
    landing_speeds: np.ndarray,
    sliding_speed: float,
    terrain,
    *,
    reversal_gap: float,
) -> list[EventRecord]:
    """The step, SLIP_ONSET and SLIP_END records of a biped run, in time order.

    `times` (N) [s]; `states` (4 x N) the LIPM state on the stance foot in force (`stance`, N);
    `other_feet` (2 x N) the other foot's (x, x_dot) [m, m/s]; `plan_kinds` (N) the swing plan's
    kind in force at each sample (swing.RECOVERY: a recovery step, else a heel strike);
    `landing_speeds` (N) the stance foot's horizontal velocity [m/s] as the plant stores it (from
    the step before the sample: at a touchdown, the velocity it landed with, before the contact
    forces of that sample acted; `states` holds the velocities at the sample times)."""
    times, states = np.asarray(times, dtype=float), np.asarray(states, dtype=float)
    records = []
    parts = segments(stance)
    for n, (a, b) in enumerate(parts):
        foot = states[:, a:b].copy()
        if n:  # the new foot lands with the velocity it had in the air: a slide after that has an onset
            foot[3, 0] = landing_speeds[a]
        records += slip_records(times[a:b], foot, sliding_speed, terrain, reversal_gap=reversal_gap)
        if n == 0:
            continue
        # The stance passed at sample a: x_a read on the old foot (the other foot now) and on the new.
        after = WalkerState(*(float(v) for v in foot[:, 0]))
        before = after._replace(x_f=float(other_feet[0, a]), x_f_dot=float(other_feet[1, a]))
        kind = EventKind.RECOVERY_STEP if int(round(plan_kinds[a - 1])) == RECOVERY else EventKind.HEEL_STRIKE
        records.append(EventRecord(float(times[a]), kind, before, mode_of(before.x_f_dot, sliding_speed), after,
                                   mode_of(after.x_f_dot, sliding_speed), terrain.mu_at(after.x_f)))  # fmt: skip
    # A step and a slide at one instant: the step first (as the LIPM's take_step records it).
    order = {EventKind.HEEL_STRIKE: 0, EventKind.RECOVERY_STEP: 0, EventKind.SLIP_END: 1, EventKind.SLIP_ONSET: 2}
    return sorted(records, key=lambda r: (r.t, order.get(r.kind, 3)))

"""WalkerVisualizer: the walker and its phase plane in Meshcat, live or recorded for replay."""

from __future__ import annotations

import functools
import io
import logging
import math

import numpy as np
from pydrake.common import MemoryFile
from pydrake.geometry import Box, Cylinder, InMemoryMesh, Mesh, Meshcat, MeshcatParams, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from drake_slip import analysis
from drake_slip.labels import Mode, Region
from drake_slip.params import Terrain, WalkerParams

REGION_RGBA = {
    Region.STABLE: Rgba(0.30, 0.75, 0.35, 1.0),
    Region.RECOVERABLE: Rgba(0.98, 0.82, 0.25, 1.0),
    Region.FALL_PRONE: Rgba(0.88, 0.30, 0.25, 1.0),
}
LEG_LINK = 0.53  # thigh and shank length of the five-link figure [m]: straight at |delta| = 0.32 m

# The scene's layout [m], x forward and z up (the 2D view looks along +y). Meshcat's 2D render mode
# keeps the view's left edge and its vertical range and shows (top - bottom) * width / height of x
# for a window of that width and height, so everything is placed within the narrowest window
# supported, MIN_ASPECT; a wider window shows blank space on the right.
MIN_ASPECT = 1.25  # width / height: 1000x800; 800x600 is 1.33, 1280x720 and 1920x1080 are 1.78
VIEW = ((-0.9, -0.9 + 2.4 * MIN_ASPECT), (-0.25, 2.15))  # ((left, right at MIN_ASPECT), (bottom, top))
PANEL = ((0.78, 2.07), (0.05, 2.05))  # the phase-plane card (a texture), right of the walker, below
#   Meshcat's 'Open Controls' bar (top right, about 20 px tall)
PLOT = ((1.05, 2.03), (0.28, 1.55))  # the card's axes: the phase window maps onto this rectangle
INCHES_PER_M = 3.0  # the card's scale: its 9 pt tick labels are 4.2 cm tall in the scene
TEXTURE_DPI = 100  # 300 texture px per m: 1:1 in a 720 px tall window (mipmaps blur a finer one in smaller windows)
CARD_STYLE = {"axes.linewidth": 1.5, "xtick.major.width": 1.5, "ytick.major.width": 1.5}
TEXT_STROKE = 0.9  # [pt] an outline in the text's colour: bolder strokes survive the texture's resampling
_MODE_TITLES = {Mode.STICK: "sticking", Mode.SLIP_FORWARD: "forward slip", Mode.SLIP_BACKWARD: "backward slip"}


def make_local_meshcat(port: int | None = None, *, quiet: bool = True) -> Meshcat:
    """A Meshcat server bound to 127.0.0.1 only (the default binds every interface; docs/drake.md §4).

    quiet: no "Meshcat listening" log line (for headless runs that only save the replay).
    """
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    if quiet:
        drake_log.setLevel(logging.WARNING)
    try:
        return Meshcat(MeshcatParams(host="localhost", port=port))
    finally:
        drake_log.setLevel(level)


@functools.lru_cache(maxsize=32)
def phase_panel_png(p: WalkerParams, mode: Mode, mu: float, window) -> bytes:
    """The phase-plane card of one contact mode and friction mu [-], as PNG bytes: the regions and
    their lines B^rs, B^rf (plots.plot_regions over the phase window ((delta_min, delta_max) [m],
    (delta_dot_min, delta_dot_max) [m/s])), ticks, axis labels, a legend and a title, at
    INCHES_PER_M, with the axes exactly on PLOT within PANEL (so the scene's markers land on them)."""
    import matplotlib
    from matplotlib import patheffects
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.text import Text

    from drake_slip import plots

    with matplotlib.rc_context(CARD_STYLE):  # heavier strokes survive the texture's resampling on screen
        (x0, x1), (z0, z1) = PANEL
        (a0, a1), (b0, b1) = PLOT
        fig = Figure(figsize=((x1 - x0) * INCHES_PER_M, (z1 - z0) * INCHES_PER_M))
        ax = fig.add_axes(((a0 - x0) / (x1 - x0), (b0 - z0) / (z1 - z0), (a1 - a0) / (x1 - x0), (b1 - b0) / (z1 - z0)))
        plots.plot_regions(p, mu, mode, ax, xlim=window[0], ylim=window[1], legend=False, title=False)
        ax.tick_params(labelsize=9)
        ax.xaxis.label.set_size(10)
        ax.yaxis.label.set_size(10)
        regions_and_lines, _ = ax.get_legend_handles_labels()  # the three regions, then B^rs and B^rf
        state = Line2D(
            [], [], ls="none", marker="o", ms=7, mfc="0.55", mec="0.55", label="the state (its region's colour)"
        )
        trace = Line2D([], [], ls="none", marker="o", ms=2.5, color="0.1", label="its trace, every 20 ms")
        handles = [*regions_and_lines[:3], state, *regions_and_lines[3:], trace]  # two columns: regions | lines
        top = (z1 - b1) / (z1 - z0)  # the card above the axes, as a figure fraction
        where = "" if mode is Mode.STICK else f", $\\mu$ = {mu:g}"
        title = f"phase plane of the contact now: {_MODE_TITLES[mode]}{where}"
        fig.text(0.5, 1.0 - 0.1 * top, title, ha="center", va="top", fontsize=10)
        fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 1.0 - 0.3 * top), ncols=2, fontsize=8.5,
                   frameon=False, handlelength=1.5, columnspacing=1.0)  # fmt: skip
        for text in fig.findobj(Text):
            text.set_path_effects([patheffects.withStroke(linewidth=TEXT_STROKE, foreground=text.get_color())])
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=TEXTURE_DPI, facecolor="white")
    return buffer.getvalue()


def textured_card(name: str, png: bytes, width: float, height: float) -> Mesh:
    """A flat width x height [m] rectangle in the x-z plane, facing -y (the 2D view), showing the PNG
    `png`, from (0, 0, 0) to (width, 0, height): an in-memory OBJ with its material and texture,
    which Meshcat embeds in its replay page. The texture is emitted, not lit, so it keeps its
    colours (Meshcat's renderer shows white as light grey)."""
    obj = (
        f"mtllib {name}.mtl\n"
        f"v 0 0 0\nv {width} 0 0\nv {width} 0 {height}\nv 0 0 {height}\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 -1 0\n"
        f"usemtl {name}\nf 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n"
    )
    mtl = f"newmtl {name}\nKa 0 0 0\nKd 0 0 0\nKs 0 0 0\nKe 1 1 1\nmap_Ke {name}.png\n"
    files = {
        f"{name}.mtl": MemoryFile(mtl, ".mtl", f"{name}.mtl"),
        f"{name}.png": MemoryFile(png, ".png", f"{name}.png"),
    }
    return Mesh(InMemoryMesh(mesh_file=MemoryFile(obj, ".obj", f"{name}.obj"), supporting_files=files))


class WalkerVisualizer(LeafSystem):
    """Draws the walker and the delta-delta_dot phase plane of its current contact mode.

    .. pydrake_system::

        name: WalkerVisualizer
        input_ports:
        - state
        - contact_mode
        - applied_cop_offset

    The scene (Meshcat's 2D render mode, looking along +y): the body and foot masses, the
    telescopic stance leg of the model, a five-link figure (torso, thighs, shanks) posed by
    two-link inverse kinematics from the CoM to each foot, the CoP, an arrow on the foot while it
    slides, the ground coloured by friction (darker blue: more slippery) and a badge above the head
    in the colour of the state's region. The view follows the walker. Beside it, the phase plane
    of the current mode and friction (a card drawn by `phase_panel_png`: the stable /
    recoverable / fall-prone regions in green / yellow / red, the lines B^rs and B^rf, ticks, axis
    labels and a legend), the moving state coloured by its region, and its trace. The layout
    (VIEW, PANEL, PLOT) fits windows of aspect MIN_ASPECT and wider. Publishes at
    `publish_period` [s]; every drawing call carries the simulation time, so a Meshcat recording
    replays the run.
    """

    def __init__(
        self,
        *,
        meshcat: Meshcat,
        params: WalkerParams,
        terrain: Terrain,
        publish_period: float = 1.0 / 30.0,
        phase_window=((-0.6, 0.4), (-0.6, 2.2)),
        ground_extent=(-2.0, 12.0),
        trace_period: float = 0.02,
    ):
        super().__init__()
        self.meshcat, self.params, self.terrain = meshcat, params, terrain
        self.phase_window = tuple((float(lo), float(hi)) for lo, hi in phase_window)  # hashable: cached cards
        self.trace_period = trace_period
        self._state_in = self.DeclareVectorInputPort("state", 4)
        self._mode_in = self.DeclareVectorInputPort("contact_mode", 1)
        self._u_in = self.DeclareVectorInputPort("applied_cop_offset", 1)
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._draw)
        self.DeclareForcedPublishEvent(self._draw)
        self._mus = sorted({terrain.mu, *(mu for _, _, mu in terrain.patches)})
        self._set_names = [f"{mode.label}_{j}" for mode in Mode for j in range(len(self._mus))]
        self._set_up_scene(ground_extent)

    @staticmethod
    def AddToBuilder(builder, plant, meshcat: Meshcat, **options) -> WalkerVisualizer:
        """Add a WalkerVisualizer fed by `plant` (a TwoMassLipmPlant) to `builder`; returns it."""
        vis = builder.AddNamedSystem(
            "visualizer", WalkerVisualizer(meshcat=meshcat, params=plant.params, terrain=plant.terrain, **options)
        )
        for name in ("state", "contact_mode", "applied_cop_offset"):
            builder.Connect(plant.GetOutputPort(name), vis.GetInputPort(name))
        return vis

    # -- The static scene -------------------------------------------------------------------

    def _phase_xy(self, delta, delta_dot):
        """Scene (x, z) [m] of a phase-plane point [m, m/s]: the phase window maps onto PLOT."""
        (d0, d1), (v0, v1) = self.phase_window
        (a0, a1), (b0, b1) = PLOT
        return a0 + (a1 - a0) * (delta - d0) / (d1 - d0), b0 + (b1 - b0) * (delta_dot - v0) / (v1 - v0)

    def _set_up_scene(self, ground_extent):
        m, p = self.meshcat, self.params
        m.Delete("/drake_slip")
        (left, right), (bottom, top) = VIEW
        m.Set2dRenderMode(RigidTransform([0.0, -5.0, 0.0]), xmin=left, xmax=right, ymin=bottom, ymax=top)
        # The walker's world, shifted every frame so the walker stays in view.
        x0, x1 = ground_extent
        edges = sorted({x0, x1, *(e for e in self.terrain.edges if x0 < e < x1)})
        for i, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
            mu = self.terrain.mu_at(0.5 * (a + b))
            shade = min(mu / 0.8, 1.0)
            rgba = Rgba(0.55 * shade + 0.15, 0.55 * shade + 0.35, 0.6 * shade + 0.4 * (1 - shade) + 0.2, 1.0)
            m.SetObject(f"/drake_slip/world/ground/{i}", Box(b - a, 0.2, 0.06), rgba)
            m.SetTransform(f"/drake_slip/world/ground/{i}", RigidTransform([0.5 * (a + b), 0.05, -0.03]))
        body = "/drake_slip/world/walker"
        m.SetObject(f"{body}/com", Sphere(0.07), Rgba(0.15, 0.25, 0.55, 1.0))
        m.SetObject(f"{body}/foot", Sphere(0.045), Rgba(0.2, 0.2, 0.2, 1.0))
        m.SetObject(f"{body}/leg/geom", Cylinder(0.008, 1.0), Rgba(0.3, 0.3, 0.3, 0.6))
        m.SetObject(f"{body}/cop", Box(0.05, 0.05, 0.02), Rgba(0.9, 0.1, 0.1, 1.0))
        m.SetObject(f"{body}/slip/geom", Cylinder(0.015, 1.0), Rgba(0.95, 0.45, 0.0, 1.0))
        m.SetObject(f"{body}/head", Sphere(0.1), Rgba(0.85, 0.7, 0.55, 1.0))
        for link in ("torso", "stance_thigh", "stance_shank", "swing_thigh", "swing_shank"):
            rgba = (
                Rgba(0.25, 0.35, 0.6, 1.0) if link.startswith("stance") or link == "torso" else Rgba(0.5, 0.6, 0.8, 1.0)
            )
            m.SetObject(f"{body}/{link}/geom", Cylinder(0.03, 1.0), rgba)
        for region, rgba in REGION_RGBA.items():
            m.SetObject(f"{body}/badge/{region.label}", Box(0.16, 0.02, 0.08), rgba)
        # The phase plane: one card per (mode, friction), behind the state and its trace.
        (x0, x1), (z0, z1) = PANEL
        for mode in Mode:
            for j, mu in enumerate(self._mus):
                path = f"/drake_slip/phase/sets/{mode.label}_{j}"
                png = phase_panel_png(p, mode, mu, self.phase_window)
                m.SetObject(path, textured_card(f"phase_{mode.label}_{j}", png, x1 - x0, z1 - z0))
                m.SetTransform(path, RigidTransform([x0, 0.05, z0]))
                m.SetProperty(path, "visible", False)
        for region, rgba in REGION_RGBA.items():
            m.SetObject(f"/drake_slip/phase/state/{region.label}", Sphere(0.03), rgba)

    # -- Every frame ----------------------------------------------------------------------------

    def _draw(self, context):
        m, p = self.meshcat, self.params
        t = context.get_time()
        x_c, x_c_dot, x_f, x_f_dot = self._state_in.Eval(context).tolist()
        mode = Mode(int(self._mode_in.Eval(context)[0]))
        u_r = float(self._u_in.Eval(context)[0])
        mu = self.terrain.mu_at(x_f)
        delta, delta_dot = x_c - x_f, x_c_dot - x_f_dot
        region = analysis.classify(delta, delta_dot, p, mode, mu)
        body = "/drake_slip/world/walker"
        m.SetTransform("/drake_slip/world", RigidTransform([-x_c, 0.0, 0.0]), t)
        com, foot = np.array([x_c, 0.0, p.z_c]), np.array([x_f, 0.0, 0.0])
        m.SetTransform(f"{body}/com", RigidTransform(com), t)
        m.SetTransform(f"{body}/foot", RigidTransform(foot + [0, 0, 0.045]), t)
        self._segment(f"{body}/leg", foot, com, t)
        m.SetTransform(f"{body}/cop", RigidTransform([x_f - u_r, -0.05, 0.0]), t)
        sliding = mode is not Mode.STICK
        m.SetProperty(f"{body}/slip", "visible", sliding, t)
        if sliding:
            tip = foot + [math.copysign(max(0.3 * abs(x_f_dot), 0.05), x_f_dot), 0.0, 0.1]
            self._segment(f"{body}/slip", foot + [0, 0, 0.1], tip, t)
        # The five-link figure: hip at the CoM, the swing foot mirrored about it and lifted.
        hip = com
        swing = np.array([2 * x_c - x_f, 0.0, 0.08 * max(0.0, 1.0 - (delta / 0.35) ** 2)])
        for leg, ankle in (("stance", foot), ("swing", swing)):
            knee, ankle = _knee(hip, ankle)
            self._segment(f"{body}/{leg}_thigh", hip, knee, t)
            self._segment(f"{body}/{leg}_shank", knee, ankle, t)
        shoulder = hip + [0.0, 0.0, 0.55]
        self._segment(f"{body}/torso", hip, shoulder, t)
        m.SetTransform(f"{body}/head", RigidTransform(shoulder + [0.0, 0.0, 0.14]), t)
        for r in Region:
            m.SetProperty(f"{body}/badge/{r.label}", "visible", r is region, t)
        m.SetTransform(f"{body}/badge", RigidTransform(shoulder + [0.0, -0.05, 0.35]), t)
        # Phase plane: the regions of this mode and friction, the state and its trace.
        shown = f"{mode.label}_{self._mus.index(mu)}"
        for name in self._set_names:
            m.SetProperty(f"/drake_slip/phase/sets/{name}", "visible", name == shown, t)
        (d0, d1), (v0, v1) = self.phase_window
        xp, zp = self._phase_xy(min(max(delta, d0), d1), min(max(delta_dot, v0), v1))
        m.SetTransform("/drake_slip/phase/state", RigidTransform([xp, -0.05, zp]), t)
        for r in Region:
            m.SetProperty(f"/drake_slip/phase/state/{r.label}", "visible", r is region, t)
        dot = f"/drake_slip/phase/trace/{int(round(t / self.trace_period))}"
        m.SetObject(dot, Sphere(0.008), Rgba(0.1, 0.1, 0.1, 0.8))
        m.SetTransform(dot, RigidTransform([xp, -0.04, zp]))
        m.SetProperty(dot, "visible", False, 0.0)
        m.SetProperty(dot, "visible", True, t)

    def _segment(self, path: str, a: np.ndarray, b: np.ndarray, t: float) -> None:
        """Pose the unit cylinder at path/geom from a to b (Meshcat animates transforms and scale)."""
        d = b - a
        length = float(np.linalg.norm(d))
        pitch = math.atan2(d[0], d[2])
        self.meshcat.SetTransform(path, RigidTransform(RotationMatrix.MakeYRotation(pitch), (a + b) / 2), t)
        self.meshcat.SetProperty(f"{path}/geom", "scale", [1.0, 1.0, max(length, 1e-6)], t)

    # -- Recording -------------------------------------------------------------------------------

    def start_recording(self) -> None:
        """Record every frame from now on (for `replay_html`), replacing any earlier recording."""
        self.meshcat.DeleteRecording()
        self.meshcat.StartRecording(frames_per_second=30.0, set_visualizations_while_recording=True)

    def finish_recording(self, root_context) -> None:
        """Draw the final state, stop recording and load the recording into Meshcat."""
        self.ForcedPublish(self.GetMyContextFromRoot(root_context))
        self.meshcat.StopRecording()
        self.meshcat.PublishRecording()

    def replay_html(self) -> str:
        """A self-contained HTML page of the scene and its recording (plays offline)."""
        return self.meshcat.StaticHtml()


def _knee(hip: np.ndarray, ankle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two-link inverse kinematics, knee forward: (knee, ankle reached) for equal links."""
    d = ankle - hip
    dist = float(np.linalg.norm(d))
    reach = 2 * LEG_LINK * 0.999
    if dist > reach:  # out of reach: a straight leg pointing at the foot
        ankle = hip + d * (reach / dist)
        d, dist = ankle - hip, reach
    half = dist / 2
    bend = math.sqrt(max(LEG_LINK**2 - half**2, 0.0))
    unit = d / dist
    forward = np.array([-unit[2], 0.0, unit[0]])  # d rotated by +90 deg in the x-z plane
    if forward[0] < 0:
        forward = -forward
    return hip + unit * half + forward * bend, ankle

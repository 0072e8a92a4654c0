"""What the viewer shows: its lights and display settings, changed only through actions.

Every change (a panel widget, a key, a mouse drag, a scripted ``action``) goes through
one of the methods named in :data:`ACTIONS`, so a script can do by name whatever the
panel does. ``version`` counts the changes that alter the relit image, so the frame
loop redraws the relit texture only when it changed (an unchanged frame redraws no
relighting at all). No GL, window or GUI library is imported here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import field as dc_field

import numpy as np

from rif.errors import InputError
from rif.core.directional import coords_direction
from rif.core.field import Field
from rif.core.lights import DirectionalLight, Light, PointLight, light_needs_depth, needs_depth_message

DISPLAY_MODES = ("relit", "truth", "error", "coverage", "depth")
LIGHT_KINDS = ("point", "directional")
POLICIES = ("clamp", "zero")
PANEL_TABS = ("lights", "display", "error", "sampling")
REQUESTS = ("auto_exposure", "fit_grid")  # actions the frame loop completes (they need GL
# or the layout): the relit image's exposure, the view that shows the whole grid
VIEW_ZOOM_RANGE = (1 / 32, 64.0)  # the view's zoom, times the fit zoom
EXPOSURE_RANGE = (-10.0, 10.0)  # stops
# Auto exposure maps this percentile of the covered, lit pixels' exposure to AUTO_TARGET
# of full scale: a few highlights may clip, the shape fills the 8-bit range.
AUTO_PERCENTILE, AUTO_TARGET = 99.0, 0.9
MAX_LIGHTS = 64  # the panel stays usable; the GL relighter itself batches 256 per draw
# A directional light must come from the camera's side (w_z < 0); widgets that edit the
# direction keep it this far from the horizon instead of refusing each keystroke.
MIN_DIRECTION_Z = 1e-3


class ActionError(InputError):
    """A scripted or typed action that cannot be applied; the message says why."""


@dataclass
class LightState:
    """One editable light.

    ``position`` ``(q, r, z)`` of a point light; ``direction`` (towards the light,
    ``z < 0``) of a directional one; the light's intensity is ``intensity * colour``
    (RGB; a one-channel field uses ``intensity`` times the colour's mean).
    """

    kind: str = "point"
    position: list[float] = dc_field(default_factory=lambda: [0.0, 0.0, 0.0])
    direction: list[float] = dc_field(default_factory=lambda: [0.0, 0.0, -1.0])
    colour: list[float] = dc_field(default_factory=lambda: [1.0, 1.0, 1.0])
    intensity: float = 1.0

    def to_light(self, channels: int) -> Light:
        """The ``rif.core.lights`` light this state describes, for a field of ``channels``."""
        if channels == 3:
            power = np.asarray(self.colour, np.float64) * self.intensity
        else:
            power = float(np.mean(self.colour)) * self.intensity
        if self.kind == "point":
            return PointLight(tuple(self.position), power)
        return DirectionalLight(tuple(self.direction), power)

    def key(self) -> tuple:
        return (self.kind, *self.position, *self.direction, *self.colour, self.intensity)

    def as_dict(self) -> dict:
        return {"kind": self.kind, "position": list(self.position),
                "direction": list(self.direction), "colour": list(self.colour),
                "intensity": self.intensity}


def light_state_from(light: Light) -> LightState:
    """A :class:`LightState` from a ``rif.core.lights`` light (RGB intensity as colour)."""
    power = np.asarray(light.intensity, np.float64)
    scale = float(power.max()) if power.size else 1.0
    colour = [1.0, 1.0, 1.0] if scale == 0 else list(np.resize(power / scale, 3))
    if isinstance(light, DirectionalLight):
        return LightState("directional", direction=list(light.direction), colour=colour,
                          intensity=scale)
    return LightState("point", position=list(light.position), colour=colour, intensity=scale)


@dataclass
class ViewerState:
    """The viewer's editable state; see :data:`ACTIONS` for the ways to change it.

    ``exposure`` is in stops: a pixel shows greylevel ``255 * E * 2**exposure / i_max``,
    sRGB-encoded unless ``srgb`` is off (linear greylevels, for measuring). ``tolerance``
    (greylevels) colours the error map. ``markers`` draws the lights over the image.
    ``view`` zooms (a factor of the fit zoom) and pans (field pixels) the image.
    """

    field: Field
    lights: list[LightState] = dc_field(default_factory=list)
    selected: int = 0
    mode: str = "relit"
    exposure: float = 0.0
    i_max: float = 1.0
    srgb: bool = True
    tolerance: float = 16.0
    policy: str = "clamp"
    markers: bool = True
    has_truth: bool = False
    view: tuple[float, float, float] = (1.0, 0.0, 0.0)  # zoom (x the fit zoom), pan u, v
    smooth: bool = False  # magnification: False nearest (blocks), True bilinear
    panel_tab: str = "lights"
    requests: set[str] = dc_field(default_factory=set)
    version: int = 0
    close_requested: bool = False
    message: str = ""

    # -- helpers ---------------------------------------------------------------------
    def _changed(self) -> None:
        self.version += 1

    def selected_light(self) -> LightState | None:
        return self.lights[self.selected] if self.lights else None

    def rif_lights(self) -> list[Light]:
        c = self.field.shape[2]
        return [x.to_light(c) for x in self.lights]

    def lights_key(self) -> tuple:
        return (self.policy, *(x.key() for x in self.lights))

    def grid_centre(self) -> tuple[float, float]:
        (qa, qb), (ra, rb) = self.field.grid.q_range, self.field.grid.r_range
        return (0.5 * (qa + qb), 0.5 * (ra + rb))

    def step(self) -> float:
        """The nudge of one key press or scroll notch: the smaller grid spacing."""
        return min(self.field.grid.dq, self.field.grid.dr)

    def _index(self, index: int | None) -> int:
        if not self.lights:
            raise ActionError("there is no light: add one first (action add_light)")
        i = self.selected if index is None else int(index)
        if not 0 <= i < len(self.lights):
            raise ActionError(f"light index {index} is out of range 0..{len(self.lights) - 1}")
        return i

    # -- actions ---------------------------------------------------------------------
    def add_light(self, kind: str | None = None, position=None, direction=None, colour=None,
                  intensity: float = 1.0) -> None:
        """Add a light and select it. Default: the kind the field samples (a point light
        at the grid's centre; on a directional field, a directional light from the grid's
        central direction)."""
        if len(self.lights) >= MAX_LIGHTS:
            raise ActionError(f"at most {MAX_LIGHTS} lights; remove one first")
        q, r = self.grid_centre()
        previous = self.selected
        if self.field.light_kind == "directional":
            kind = kind or "directional"
            centre = [float(x) for x in coords_direction(q, r)]
            self.lights.append(LightState("directional", [0.0, 0.0, 0.0], centre))
        else:
            kind = kind or "point"
            self.lights.append(LightState("point", [q, r, 0.0]))
        self.selected = len(self.lights) - 1
        try:
            self.set_light(None, kind=kind, position=position, direction=direction,
                           colour=colour, intensity=intensity)
        except ActionError:
            self.lights.pop()
            self.selected = previous
            raise

    def remove_light(self, index: int | None = None) -> None:
        """Remove the selected light (or ``index``)."""
        i = self._index(index)
        del self.lights[i]
        self.selected = min(self.selected, max(0, len(self.lights) - 1))
        self._changed()

    def select_light(self, index: int) -> None:
        self.selected = self._index(index)

    def set_light(self, index: int | None = None, *, kind=None, position=None, direction=None,
                  colour=None, intensity=None) -> None:
        """Set any of a light's fields; each value is checked before anything changes."""
        light = self.lights[self._index(index)]
        new = LightState(light.kind, list(light.position), list(light.direction),
                         list(light.colour), light.intensity)
        if kind is not None:
            if kind not in LIGHT_KINDS:
                raise ActionError(f"light kind must be one of {LIGHT_KINDS}, not {kind!r}")
            new.kind = kind
        if position is not None:
            new.position = _vector(position, "position")
        if direction is not None:
            d = _vector(direction, "direction")
            n = math.sqrt(sum(x * x for x in d))
            if not n > 0 or d[2] / n >= 0:
                raise ActionError(f"light direction must be non-zero with z < 0 (towards the "
                                  f"camera's side), not {direction}")
            new.direction = [x / n for x in d]
        if colour is not None:
            c = _vector(colour, "colour")
            if min(c) < 0:
                raise ActionError(f"light colour must be >= 0, not {colour}")
            new.colour = c
        if intensity is not None:
            if not (math.isfinite(float(intensity)) and float(intensity) >= 0):
                raise ActionError(f"light intensity must be finite and >= 0, not {intensity}")
            new.intensity = float(intensity)
        if self.field.depth is None and light_needs_depth(new.to_light(self.field.shape[2]),
                                                          self.field.light_kind):
            raise ActionError(f"{needs_depth_message(self.field.light_kind)}; or keep the light "
                              + ("directional" if self.field.light_kind == "directional" else "at z = 0"))
        light.__dict__.update(new.__dict__)
        self._changed()

    def move_light(self, q: float, r: float, z: float | None = None) -> None:
        """Move the selected point light to ``(q, r[, z])``."""
        light = self.lights[self._index(None)]
        self.set_light(None, position=[q, r, light.position[2] if z is None else z])

    def move_light_z(self, dz: float) -> None:
        """Move the selected point light along z by ``dz`` (off the qr plane)."""
        light = self.lights[self._index(None)]
        q, r, z = light.position
        self.set_light(None, position=[q, r, z + float(dz)])

    def set_mode(self, mode: str) -> None:
        if mode not in DISPLAY_MODES:
            raise ActionError(f"display mode must be one of {DISPLAY_MODES}, not {mode!r}")
        if mode in ("truth", "error") and not self.has_truth:
            raise ActionError(f"display mode {mode!r} needs the field's scene: rif view FIELD "
                              "--scene SCENE")
        if mode == "depth" and self.field.depth is None:
            raise ActionError("display mode 'depth' needs a field with depth (a Z channel)")
        self.mode = mode

    def set_exposure(self, stops: float) -> None:
        self.exposure = min(max(_finite(stops, "exposure"), EXPOSURE_RANGE[0]), EXPOSURE_RANGE[1])

    def auto_exposure(self) -> None:
        """Set the exposure from the relit image (done by the frame loop, which has it)."""
        self.requests.add("auto_exposure")

    def nudge_light(self, dq: float = 0.0, dr: float = 0.0, dz: float = 0.0) -> None:
        """Move the selected point light by ``(dq, dr, dz)`` grid steps (:meth:`step`)."""
        light = self.lights[self._index(None)]
        if light.kind != "point":
            raise ActionError("nudges move point lights; drag a directional light, or edit "
                              "its direction in the panel")
        s = self.step()
        q, r, z = light.position
        self.set_light(None, position=[q + _finite(dq, "dq") * s, r + _finite(dr, "dr") * s,
                                       z + _finite(dz, "dz") * s])

    def set_view(self, zoom: float | None = None, pan=None) -> None:
        """Zoom (a factor of the fit zoom) and pan (field pixels ``[u, v]``) the image."""
        z = self.view[0] if zoom is None else _finite(zoom, "zoom")
        if not VIEW_ZOOM_RANGE[0] <= z <= VIEW_ZOOM_RANGE[1]:
            raise ActionError(f"zoom must be in {VIEW_ZOOM_RANGE[0]:g}..{VIEW_ZOOM_RANGE[1]:g} "
                              f"(times the fit zoom), not {zoom}")
        if pan is None:
            pu, pv = self.view[1:]
        else:
            try:
                pu, pv = (_finite(x, "pan") for x in pan)
            except (TypeError, ValueError):
                raise ActionError(f"pan must be [u, v] field pixels, not {pan!r}") from None
        self.view = (z, pu, pv)

    def reset_view(self) -> None:
        self.view = (1.0, 0.0, 0.0)

    def fit_grid(self) -> None:
        """Zoom out until the whole light grid lies under the image area (done by the
        frame loop, which knows the area)."""
        self.requests.add("fit_grid")

    def set_smooth(self, on: bool) -> None:
        self.smooth = bool(on)

    def set_panel_tab(self, tab: str) -> None:
        if tab not in PANEL_TABS:
            raise ActionError(f"panel tab must be one of {PANEL_TABS}, not {tab!r}")
        self.panel_tab = tab

    def set_i_max(self, value: float) -> None:
        v = _finite(value, "I_max")
        if not v > 0:
            raise ActionError(f"I_max must be > 0, not {value}")
        self.i_max = v

    def set_srgb(self, on: bool) -> None:
        self.srgb = bool(on)

    def set_tolerance(self, greylevels: float) -> None:
        v = _finite(greylevels, "tolerance")
        if not v > 0:
            raise ActionError(f"tolerance must be > 0 greylevels, not {greylevels}")
        self.tolerance = v

    def set_policy(self, policy: str) -> None:
        if policy not in POLICIES:
            raise ActionError(f"out-of-grid policy must be one of {POLICIES}, not {policy!r}")
        self.policy = policy
        self._changed()

    def set_markers(self, on: bool) -> None:
        self.markers = bool(on)

    def close(self) -> None:
        self.close_requested = True

    def apply(self, name: str, args: dict | None = None) -> None:
        """Run the action ``name`` with keyword ``args`` (a script's ``action`` step)."""
        if name not in ACTIONS:
            raise ActionError(f"unknown action {name!r}; actions are {', '.join(ACTIONS)}")
        try:
            getattr(self, name)(**(args or {}))
        except TypeError as exc:
            raise ActionError(f"action {name}: bad arguments {args}: {exc}") from None

    def summary(self) -> dict:
        return {"lights": [x.as_dict() for x in self.lights], "selected": self.selected,
                "mode": self.mode, "exposure": self.exposure, "i_max": self.i_max,
                "srgb": self.srgb, "tolerance": self.tolerance, "policy": self.policy,
                "view": list(self.view), "smooth": self.smooth, "panel_tab": self.panel_tab}


ACTIONS = (
    "add_light", "remove_light", "select_light", "set_light", "move_light", "move_light_z",
    "nudge_light", "set_mode", "set_exposure", "auto_exposure", "set_i_max", "set_srgb",
    "set_tolerance", "set_policy", "set_markers", "set_view", "reset_view", "fit_grid",
    "set_smooth", "set_panel_tab", "close",
)


def auto_exposure_stops(image: np.ndarray, i_max: float, covered: np.ndarray | None = None,
                        percentile: float = AUTO_PERCENTILE, target: float = AUTO_TARGET) -> float:
    """The exposure (stops) that maps the ``percentile`` of the lit pixels' exposure
    (max over channels of ``image`` ``(H, W, C)``, over ``covered`` pixels with ``E > 0``)
    to ``target`` of full scale, within :data:`EXPOSURE_RANGE`; 0 for a black image."""
    e = np.asarray(image, np.float64).max(axis=-1)
    keep = e > 0 if covered is None else (e > 0) & covered
    if not keep.any():
        return 0.0
    level = float(np.percentile(e[keep], percentile))
    stops = math.log2(target * i_max / level)
    return min(max(stops, EXPOSURE_RANGE[0]), EXPOSURE_RANGE[1])


def _vector(value, name: str) -> list[float]:
    try:
        v = [float(x) for x in value]
    except (TypeError, ValueError):
        raise ActionError(f"light {name} must be 3 numbers, not {value!r}") from None
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise ActionError(f"light {name} must be 3 finite numbers, not {value!r}")
    return v


def _finite(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ActionError(f"{name} must be a number, not {value!r}") from None
    if not math.isfinite(v):
        raise ActionError(f"{name} must be finite, not {value}")
    return v

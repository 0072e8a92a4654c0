"""The viewer on a directional field, no window: the drag maps the image onto the
grid's (u, v) extent and the marker sits under the cursor; default lights and the
depth rule follow the field's kind."""

from __future__ import annotations

import numpy as np
import pytest

import rif
from app.viewer.mapping import grid_direction_under, marker_pixel
from app.viewer.state import ActionError, LightState, ViewerState
from rif.core.directional import direction_coords
from rif.core.relight import relight

from tests.helpers import fresh_rng, random_field


def _directional(field: rif.Field, depth: bool = True) -> rif.Field:
    return rif.Field(field.samples, field.grid, field.camera, field.i_max,
                     depth=field.depth if depth else None, light_kind="directional")


def test_drag_maps_the_image_onto_the_grid_and_the_marker_follows():
    rng = fresh_rng("viewer-directional-drag")
    field = _directional(random_field(rng, depth=True))
    g, (w, h) = field.grid, (field.camera.width, field.camera.height)
    # the image's outer edges are the grid's edges
    np.testing.assert_allclose(direction_coords(grid_direction_under(field, -0.5, -0.5)),
                               (g.q0, g.r0), atol=1e-12)
    np.testing.assert_allclose(direction_coords(grid_direction_under(field, w - 0.5, h - 0.5)),
                               (g.q_range[1], g.r_range[1]), atol=1e-12)
    for _ in range(20):
        u, v = rng.uniform(-0.5, w - 0.5), rng.uniform(-0.5, h - 0.5)
        d = grid_direction_under(field, u, v)
        assert d[2] < 0 and abs(np.linalg.norm(d) - 1) < 1e-12
        at = marker_pixel(field, LightState("directional", direction=list(d)))
        np.testing.assert_allclose(at, (u, v), atol=1e-9)
    right = direction_coords(grid_direction_under(field, w - 1, h / 2))
    left = direction_coords(grid_direction_under(field, 0, h / 2))
    assert right[0] > left[0]  # dragging right moves the light towards +x (image right)


def test_default_light_and_depth_rule_follow_the_field_kind():
    rng = fresh_rng("viewer-directional-state")
    field = _directional(random_field(rng, depth=False), depth=False)
    state = ViewerState(field)
    state.add_light()
    light = state.selected_light()
    g = field.grid
    centre = (0.5 * sum(g.q_range), 0.5 * sum(g.r_range))
    assert light.kind == "directional"
    np.testing.assert_allclose(direction_coords(light.direction), centre, atol=1e-12)
    with pytest.raises(ActionError, match="directional field need depth"):
        state.add_light("point")
    assert len(state.lights) == 1
    relit = relight(field, state.rif_lights())
    assert relit.image.max() > 0  # relit without depth

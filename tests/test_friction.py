"""Friction cones written out by hand: margins of forces inside, on and outside the cone, and the
notes on contacts the linear model cannot follow in every direction (sliding or unloaded)."""

import numpy as np
import pytest

from graspkit.model.friction import ON_BOUNDARY, boundary_notes, cones_for

LABELS = ["contact 0 (a)", "contact 1 (b)", "contact 2 (c)"]


def test_margins_are_normal_force_less_the_scaled_tangential():
    cones = cones_for(6, [3, 3, 4], mu=0.5, mu_t=0.01)
    fc = np.array([2.0, 0.3, 0.4, 1.0, 0.5, 0.0, 1.0, 0.0, 0.3, 0.004])
    # |f_t| / mu: 0.5 / 0.5 = 1; 0.5 / 0.5 = 1; soft finger: hypot(0.3 / 0.5, 0.004 / 0.01) = hypot(0.6, 0.4)
    np.testing.assert_allclose(cones.margins(fc), [2.0 - 1.0, 1.0 - 1.0, 1.0 - np.hypot(0.6, 0.4)], atol=1e-15)


def test_boundary_notes_name_the_sliding_and_the_unloaded_contacts():
    cones = cones_for(6, [3, 3, 3], mu=1.0)
    fc = np.array([2.0, 0.5, 0.0,  # inside: margin 1.5
                   1.0, 0.6, 0.8,  # on the boundary: |f_t| = 1 = mu f_n
                   0.0, 0.0, 0.0])  # touching, no force
    notes = boundary_notes(cones, fc, LABELS)
    assert len(notes) == 2
    sliding, unloaded = notes
    assert "cone's boundary" in sliding and "contact 1 (b)" in sliding and "normal force 1 N" in sliding
    assert "no normal force" in unloaded and "contact 2 (c)" in unloaded
    assert not any("contact 0" in n for n in notes)


@pytest.mark.parametrize("inside", [2 * ON_BOUNDARY, 0.5])
def test_contacts_inside_their_cones_get_no_note(inside):
    cones = cones_for(6, [3, 3], mu=1.0)
    t = 1.0 - inside  # margin = inside x f_n
    fc = np.array([1.0, t, 0.0, 3.0, 0.0, 3 * t])
    assert boundary_notes(cones, fc, LABELS) == []


def test_welded_contacts_have_no_cone():
    cones = cones_for(6, [6], mu=1.0)
    assert boundary_notes(cones, np.array([0.0, 5.0, 0.0, 0.0, 0.0, 1.0]), LABELS) == []

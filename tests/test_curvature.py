import numpy as np
import pytest

from cagetrack.geom.curvature import max_principal_curvature
from cagetrack.synth.figures import capsule


def sphere(radius, subdivisions=4):
    import pymeshlab
    ms = pymeshlab.MeshSet()
    ms.create_sphere(radius=radius, subdiv=subdivisions)
    m = ms.current_mesh()
    return m.vertex_matrix(), m.face_matrix()


@pytest.mark.parametrize("radius", [0.05, 2.0])
def test_a_sphere_bends_by_one_over_its_radius(radius):
    v, f = sphere(radius)
    err = np.abs(max_principal_curvature(v, f) * radius - 1.0)
    # Exact but for the icosphere's 12 irregular vertices (valence 5), where the discrete
    # estimate is off: aggregate over neighbourhoods, as the callers do.
    assert np.percentile(err, 90) < 0.002 and (err > 0.02).sum() == 12


def test_a_cylinder_bends_by_one_over_its_radius_around_and_not_along():
    v, f = capsule(length=1.0, radius=0.1, around=48)
    k = max_principal_curvature(v, f)
    # 1 / R around the cylinder and on its caps, nowhere 2 / R (the mean curvature
    # doubled) or 0 (along the axis).
    assert np.percentile(np.abs(k * 0.1 - 1.0), 90) < 0.05

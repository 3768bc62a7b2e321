import math

import numpy as np

import jtongue
from jtongue.model import MIRROR


def _p(**kw):
    return jtongue.ShapeParams.default().replace(**kw)


def test_consistent_convention_matches_values_worked_out_by_hand():
    # tip at the origin; first edge straight back (a1 = 0), a 90 degree bend down at vl1,
    # no bend at vl2; laterals horizontal.
    p = _p(x0=0.0, y0=0.0, z0=0.0, l1=10.0, l2=20.0, l3=30.0, a1=0.0, a2=math.pi / 2, a3=0.0,
           l4=5.0, l5=6.0, l6=7.0, l7=8.0, l8=9.0, l9=4.0,
           c4=0.0, c5=0.0, c6=0.0, c7=0.0, c8=0.0, c9=math.pi / 2)
    P = np.asarray(jtongue.skeleton(p))
    expected = np.array([
        [0, 0, 0], [-10, 0, 0], [-10, -20, 0], [-10, -50, 0],
        [-10, 0, -5], [-10, 0, 6],           # at vl1
        [-10, -20, -7], [-10, -20, 8],       # at vl2
        [-10, -50, -9],                      # at vl3, horizontal
        [-10 - 4.0, -50, 0],                 # c9 = 90 deg: along the dorsal normal of edge 3
    ], dtype=float)  # fmt: skip
    np.testing.assert_allclose(P, expected, atol=1e-12)


def test_median_lengths_and_lateral_lengths_are_the_parameters():
    p = jtongue.ShapeParams.default()
    P = np.asarray(jtongue.skeleton(p))
    d = p.to_dict()
    for (i, j), name in zip([(0, 1), (1, 2), (2, 3)], ["l1", "l2", "l3"], strict=True):
        assert abs(np.linalg.norm(P[j] - P[i]) - d[name]) < 1e-12
    from jtongue.model import LATERAL_PARENT

    for k, parent in LATERAL_PARENT.items():
        assert abs(np.linalg.norm(P[k] - P[parent]) - d[f"l{k}"]) < 1e-12


def test_lateral_edges_are_perpendicular_to_the_median():
    P = np.asarray(jtongue.skeleton(jtongue.ShapeParams.default()))
    t1 = (P[1] - P[0]) / np.linalg.norm(P[1] - P[0])
    t2 = (P[2] - P[1]) / np.linalg.norm(P[2] - P[1])
    tangent = (t1 + t2) / np.linalg.norm(t1 + t2)
    for k in (4, 5):
        assert abs(np.dot(P[k] - P[1], tangent)) < 1e-9


def test_symmetric_params_give_a_mirror_symmetric_skeleton_and_asymmetry_is_expressible():
    P = np.asarray(jtongue.skeleton(jtongue.ShapeParams.default()))
    mirrored = P[MIRROR] * np.array([1, 1, -1])
    np.testing.assert_allclose(mirrored, P, atol=1e-12)
    Q = np.asarray(jtongue.skeleton(_p(c4=0.3, c5=-0.3)))  # twist
    assert Q[4, 1] > Q[1, 1] + 3 and Q[5, 1] < Q[1, 1] - 3  # right side up, left side down


def test_paper_equations_verbatim_against_hand_values():
    l = [10, 20, 30, 1, 2, 3, 4, 5, 6]
    a = [math.pi / 2, 0.0, math.pi / 2, 0.0, math.pi / 2, 0.0]
    P = np.asarray(jtongue.skeleton_paper_equations(1.0, 2.0, 3.0, l, a))
    # vl1 = vl0 + (l1 sin a1, -l1 cos a1, 0) = (11, 2, 3)
    # vl2 = vl1 + (-l2 sin a2, l2 cos a2, 0) = (11, 22, 3)
    # vl3 = vl2 + (l3 sin a3, -l3 cos a3, 0) = (41, 22, 3)
    # vl4 = (vl1.x + l4 sin a1, vl1.y, vl1.z - l4 cos a1) = (12, 2, 3)
    # vl5 = (vl1.x + l5 sin a2, vl1.y, vl1.z + l5 cos a2) = (11, 2, 5)
    # vl6 = (vl2.x + l6 sin a3, vl2.y, vl2.z - l6 cos a3) = (14, 22, 3)
    # vl7 = (vl2.x + l7 sin a4, ., vl2.z + l7 cos a4) = (11, 22, 7)
    # vl8 = (vl3.x + l8 sin a5, ., vl3.z - l8 cos a5) = (46, 22, 3)
    # vl9 = (vl3.x + l9 sin a6, ., vl3.z + l9 cos a6) = (41, 22, 9)
    expected = [[1, 2, 3], [11, 2, 3], [11, 22, 3], [41, 22, 3], [12, 2, 3], [11, 2, 5],
                [14, 22, 3], [11, 22, 7], [46, 22, 3], [41, 22, 9]]
    np.testing.assert_allclose(P, expected, atol=1e-12)


def test_paper_equations_fold_back_with_equal_angles():
    # The inconsistency docs/model.md (Skeleton) describes: with a1 = a2 = a3 the second edge
    # runs back along the first, so vl2 lies on the line vl0-vl1 and the chain cannot be smooth.
    a = 0.4
    P = np.asarray(jtongue.skeleton_paper_equations(0, 0, 0, [10, 6, 10, 1, 1, 1, 1, 1, 1],
                                                   [a, a, a, 0, 0, 0]))
    u = (P[1] - P[0]) / np.linalg.norm(P[1] - P[0])
    w = P[2] - P[0]
    assert np.linalg.norm(w - np.dot(w, u) * u) < 1e-12  # vl2 on the line vl0-vl1
    assert np.dot(P[2] - P[1], P[1] - P[0]) < 0  # pointing back
    # the consistent convention with equal turning angles is a smooth arc instead
    Q = np.asarray(jtongue.skeleton(_p(a1=a, a2=0.3, a3=0.3)))
    e1, e2, e3 = Q[1] - Q[0], Q[2] - Q[1], Q[3] - Q[2]
    ang = [math.acos(np.dot(x, y) / np.linalg.norm(x) / np.linalg.norm(y))
           for x, y in ((e1, e2), (e2, e3))]
    np.testing.assert_allclose(ang, [0.3, 0.3], atol=1e-12)

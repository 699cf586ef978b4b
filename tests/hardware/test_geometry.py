"""Dimensions measured on the generated parts: axis distances, ring position, contacts,
end stops. Issue 5: l_h1 and l_h2 within 0.2 mm for several sizes."""

from __future__ import annotations

import math

import pytest
import trimesh
from build123d import Axis
from dummyarm.hardware.layout import key_dimensions
from dummyarm.hardware.massprops import link_mass_properties

from tests.support.hw_measure import AXLE_PIN_BORE_R_MM, AXLE_PIN_HOLE_R_MM, y_axis_x

TOL_MM = 0.2
CONTACT_MM = 1e-6


def overlap_mm3(a, b) -> float:
    common = a & b
    return 0.0 if common is None else common.volume


def measured_l1(model) -> float:
    shoulder = y_axis_x(model.parts["humerus_shoulder_end"].solid, AXLE_PIN_BORE_R_MM)
    elbow = y_axis_x(model.parts["humerus_elbow_end"].solid, AXLE_PIN_HOLE_R_MM)
    return elbow - shoulder


def measured_l2(model) -> float:
    elbow = y_axis_x(model.parts["elbow_block"].solid, AXLE_PIN_BORE_R_MM)
    return model.parts["grasp_ring"].solid.bounding_box().center().X - elbow


def humerus_length(model) -> float:
    return (
        model.parts["humerus_elbow_end"].solid.bounding_box().max.X
        - model.parts["humerus_shoulder_end"].solid.bounding_box().min.X
    )


def test_axis_distances_match_the_requested_lengths(models):
    for (l1, l2), model in models.items():
        assert measured_l1(model) == pytest.approx(l1, abs=TOL_MM), (l1, l2)
        assert measured_l2(model) == pytest.approx(l2, abs=TOL_MM), (l1, l2)


def test_changing_l1_changes_the_humerus_and_only_its_shaft_by_the_same_amount(paper):
    short, long_ = paper[(270.0, 200.0)], paper[(330.0, 200.0)]
    delta = 60.0
    assert humerus_length(long_) - humerus_length(short) == pytest.approx(delta, abs=1e-6)
    shaft = lambda m: m.parts["humerus_shaft"].solid.bounding_box().size.X  # noqa: E731
    assert shaft(long_) - shaft(short) == pytest.approx(delta, abs=1e-6)
    for name in ("humerus_shoulder_end", "humerus_elbow_end", "elbow_block", "forearm", "hand"):
        assert long_.parts[name].solid.volume == pytest.approx(short.parts[name].solid.volume, rel=1e-9), name


@pytest.mark.parametrize(
    "a, b",
    [
        ("humerus_shoulder_end", "humerus_shaft"),
        ("humerus_shaft", "humerus_elbow_end"),
        ("forearm", "forearm_holder"),
        ("forearm_holder", "forearm_holder_lid"),
        ("forearm_holder_lid", "grasp_ring"),
        ("forearm", "wrist_block"),
    ],
)
def test_modular_pieces_touch_without_overlapping(paper, a, b):
    """The ring's place comes from the stack collar - holder - lid - ring, and the humerus'
    length from its three pieces: each pair must meet face to face."""
    model = paper[(300.0, 180.0)]
    sa, sb = model.parts[a].solid, model.parts[b].solid
    assert sa.distance_to(sb) < CONTACT_MM
    assert overlap_mm3(sa, sb) < 1e-3


def test_key_dimensions_are_those_of_the_parts(models, params):
    for (l1, l2), model in models.items():
        key = key_dimensions(params.with_lengths(l1, l2))
        assert key["elbow_flexion_axis_mm"][0] - key["shoulder_flexion_axis_mm"][0] == pytest.approx(
            measured_l1(model), abs=1e-6
        )
        assert key["ring_centre_mm"][0] - key["elbow_flexion_axis_mm"][0] == pytest.approx(
            measured_l2(model), abs=1e-6
        )
    assert key["shoulder_height_mm"] == pytest.approx(params.shoulder_height_mm, abs=0.05)
    table_top = min(m.parts["shoulder_mount"].solid.bounding_box().min.Z for m in models.values())
    profile = params.mount["profile_mm"]
    # The mount's cheeks hang beside the profile; the plate rests on its top.
    plate_bottom = key["table_z_mm"] + profile
    assert table_top < plate_bottom < 0


def turned(solid, frame, angle_deg):
    """The solid turned about a joint's axis (layout frame) by angle_deg."""
    return solid.rotate(Axis(frame.origin, frame.axis), angle_deg)


KNUCKLES = [
    ("shoulder_flexion", "shoulder_rotation_block", "humerus_shoulder_end"),
    ("elbow_flexion", "humerus_elbow_end", "elbow_block"),
    ("wrist_flexion", "wrist_block", "hand"),
]
BEYOND_DEG = 4.0  # past an end stop, the pin must run into the end of its groove
INSIDE_DEG = 1.5


@pytest.mark.parametrize("joint, fixed, moving", KNUCKLES)
def test_end_stops_allow_exactly_the_joint_range(paper, joint, fixed, moving):
    model = paper[(300.0, 200.0)]
    frame = model.layout.joints[joint]
    lo, hi = frame.range_deg
    a, b = model.parts[fixed].solid, model.parts[moving].solid
    for q in (lo + INSIDE_DEG, (lo + hi) / 2, hi - INSIDE_DEG):
        assert overlap_mm3(a, turned(b, frame, q)) < 1e-3, f"{joint} jams at {q} deg"
    for q in (lo - BEYOND_DEG, hi + BEYOND_DEG):
        assert overlap_mm3(a, turned(b, frame, q)) > 0.01, f"{joint} passes its end stop at {q} deg"


def test_joint_ranges_fit_the_potentiometer_travel(params):
    travel = params.potentiometer["electrical_travel_deg"]
    for j in params.joints:
        assert j.range_deg[1] - j.range_deg[0] <= travel, j.name


def test_mesh_of_a_part_keeps_its_volume(paper):
    from dummyarm.hardware.mesh import to_mesh

    solid = paper[(300.0, 200.0)].parts["grasp_ring"].solid
    mesh = to_mesh(solid, "ring")
    assert isinstance(mesh, trimesh.Trimesh)
    assert mesh.volume == pytest.approx(solid.volume, rel=0.01)
    assert math.isclose(mesh.bounds[1][0] - mesh.bounds[0][0], 30.0, abs_tol=1e-6)


def test_link_centres_of_mass_lie_along_their_links(paper):
    model = paper[(300.0, 200.0)]
    lay = model.layout
    x, y, z = link_mass_properties(model, "upper_arm").centre_mm
    assert 0 < x < lay.elbow_axis_x and abs(y) < 5 and abs(z) < 5
    x, y, z = link_mass_properties(model, "forearm").centre_mm
    assert lay.elbow_axis_x < x < lay.wrist_axis_x + model.params.hand_length_mm and abs(y) < 5 and abs(z) < 5


OVERHANG_DEG = 45.0
# What a part printed without supports may still have facing down: bridges over pockets and
# the crowns of horizontal holes. Real overhangs (cheeks, fork bases, collars) are far larger
# and those parts say "supports: ..." in the BOM.
BRIDGES_ALLOWANCE_MM2 = 800.0


def test_parts_printed_without_supports_have_no_large_overhangs(built_meshes):
    model, meshes = built_meshes
    for name, mesh in meshes.items():
        if model.parts[name].supports != "none":
            continue
        down = mesh.face_normals[:, 2] < -math.cos(math.radians(OVERHANG_DEG))
        off_bed = mesh.triangles_center[:, 2] > 0.5
        area = mesh.area_faces[down & off_bed].sum()
        assert area < BRIDGES_ALLOWANCE_MM2, f"{name}: {area:.0f} mm2 overhanging"


def test_walls_between_neighbouring_cavities_are_at_least_the_minimum(params):
    """Where two cuts come closest by design: the stop groove and the pot pocket under it, the
    hub's shaft socket and its axle bore, a bone's wire slot and its spigot socket."""
    from dummyarm.hardware import joint
    from dummyarm.hardware.dims import derive
    from dummyarm.hardware.layout import layout
    from dummyarm.hardware.parts.humerus import bone, socket

    k = derive(params)
    wall = float(params.print["min_wall_mm"])
    for j in params.joints:
        groove = joint.knuckle_pot_arm(k, j.range_deg).cut[-1]
        pocket = joint.pot_cavity(k, k.knuckle_r, False)[0]
        assert groove.distance_to(pocket) >= wall - 1e-6, j.name
    hub = joint.knuckle_hub(k, (0.0, 90.0), params.potentiometer["flat_at_mid_deg"])
    d_socket, axle = hub.cut[1], hub.cut[2]
    assert d_socket.distance_to(axle) >= wall - 1e-6
    lay = layout(params)
    x0 = lay.x_humerus_shoulder_end
    slot = bone(lay, x0, x0 + 50).cut[0]
    spigot_socket = socket(lay, x0, 1).cut[0]
    assert slot.distance_to(spigot_socket) >= wall - 1e-6

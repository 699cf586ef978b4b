"""The twin's MJCF uses the CAD's dimensions (both from hardware/params.toml) and the robot's FK."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from dummyarm import params as hw
from dummyarm.hardware.layout import key_dimensions
from dummyarm.robot import kinematics
from dummyarm.twin import inertials, mjcf


@pytest.mark.parametrize(("l1", "l2"), [(330.0, 200.0), (270.0, 180.0)])
def test_dummy_joints_ring_and_table_match_the_cad(l1, l2):
    params = hw.load().with_lengths(l1, l2)
    cad = key_dimensions(params)
    model = mujoco.MjModel.from_xml_string(mjcf.scene(params))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    # CAD assembly frame -> world: turned 180 deg about z, origin on the shoulder flexion axis
    origin = np.array(mjcf.layout(params).shoulder_pos_m)
    to_cad = np.diag([-1.0, -1.0, 1.0])

    def cad_point(world: np.ndarray) -> np.ndarray:
        return to_cad @ (world - origin) * 1000

    for name, frame in cad["joints"].items():
        j = model.joint(name).id
        np.testing.assert_allclose(cad_point(data.xanchor[j]), frame["origin_mm"], atol=1e-6)
        np.testing.assert_allclose(to_cad @ data.xaxis[j], frame["axis"], atol=1e-9)
        assert tuple(np.degrees(model.jnt_range[j])) == pytest.approx(frame["range_deg"])
    ring = data.site_xpos[model.site("ring").id]
    np.testing.assert_allclose(cad_point(ring), cad["ring_centre_mm"], atol=1e-6)
    elbow = data.site_xpos[model.site("elbow").id]
    np.testing.assert_allclose(cad_point(elbow), cad["elbow_flexion_axis_mm"], atol=1e-6)
    table_top = model.geom("table").pos[2] + model.geom("table").size[2]
    assert (table_top - origin[2]) * 1000 == pytest.approx(cad["table_z_mm"])
    ring_geom = model.geom("ring").id
    assert model.geom_size[ring_geom][0] * 2000 == pytest.approx(cad["ring_diameter_mm"])


def test_masses_are_the_papers():
    params = hw.load()
    model = mujoco.MjModel.from_xml_string(mjcf.scene(params))
    humerus = model.body_mass[model.body("humerus").id]
    forearm_and_hand = model.body_mass[model.body("forearm").id] + model.body_mass[model.body("hand").id]
    assert humerus == pytest.approx(1.55, rel=1e-5)
    assert forearm_and_hand == pytest.approx(1.317, rel=1e-5)


@pytest.mark.parametrize(("l1", "l2"), [(300.0, 200.0), (285.0, 190.0)])
def test_dummy_bodies_carry_the_cads_centres_of_mass_and_inertias(l1, l2):
    """From dummy_inertials.json (the CAD's numbers), between the built sizes interpolated."""
    params = hw.load().with_lengths(l1, l2)
    model = mujoco.MjModel.from_xml_string(mjcf.scene(params))
    for name, body in inertials.dummy_inertials(params).items():
        b = model.body(name).id
        assert model.body_mass[b] == pytest.approx(body.mass_kg)
        np.testing.assert_allclose(model.body_ipos[b], body.centre_m, atol=1e-9)
        xx, yy, zz, xy, xz, yz = body.inertia_kg_m2
        tensor = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        np.testing.assert_allclose(np.sort(model.body_inertia[b]), np.linalg.eigvalsh(tensor), rtol=1e-5)
    # The forearm link's centre lies far out: the hand carries much of its shot (docs/assembly.md).
    fore, hand = inertials.dummy_inertials(params)["forearm"], inertials.dummy_inertials(params)["hand"]
    wrist_m = (key_dimensions(params)["wrist_axis_mm"][0] - l1) / 1000
    centre_x = (fore.mass_kg * fore.centre_m[0] + hand.mass_kg * (wrist_m + hand.centre_m[0])) / (
        fore.mass_kg + hand.mass_kg
    )
    assert l2 / 1000 < centre_x < wrist_m + params.hand_length_mm / 1000


def test_a_parameter_file_with_other_link_masses_is_refused_by_the_twin():
    import dataclasses

    from dummyarm.errors import DummyarmError

    with pytest.raises(DummyarmError, match="regenerate them"):
        mjcf.scene(dataclasses.replace(hw.load(), m1_kg=2.0))


def test_robot_grasp_frame_is_the_hosts_tcp():
    model = mujoco.MjModel.from_xml_string(mjcf.scene(hw.load()))
    data = mujoco.MjData(model)
    site = model.site("grasp").id
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, 7)
        data.qpos[:7] = q
        mujoco.mj_kinematics(model, data)
        pose = kinematics.tcp_pose(q)
        np.testing.assert_allclose(data.site_xpos[site], pose[:3, 3], atol=1e-9)
        np.testing.assert_allclose(data.site_xmat[site].reshape(3, 3), pose[:3, :3], atol=1e-9)


def test_dummy_joints_resist_turning_as_the_parameter_file_says():
    """Each hinge's dry friction, damping and armature are its params.toml entry; the wrist is damped."""
    import dataclasses

    params = hw.load()
    model = mujoco.MjModel.from_xml_string(mjcf.scene(params))
    for j in params.joints:
        dof = model.joint(j.name).dofadr[0]
        assert model.dof_frictionloss[dof] == pytest.approx(j.friction_nm)
        assert model.dof_damping[dof] == pytest.approx(j.damping_nms)
        assert model.dof_armature[dof] == pytest.approx(j.armature_kg_m2)
    high = params.friction["pot_torque_nm"][1]
    assert all(high <= j.friction_nm for j in params.joints)  # a pot's torque at least, plus its bearing
    assert params.joint("wrist_flexion").damping_nms >= 0.2  # below it the knock nears 40 N (params.toml)
    # the wrist damper's rating is the damping at the speed it is rated at
    rated = params.friction["wrist_damper_rated_torque_nm"]
    speed_rad_s = params.friction["wrist_damper_rated_speed_rpm"] * 2 * np.pi / 60
    assert rated / speed_rad_s == pytest.approx(params.joint("wrist_flexion").damping_nms, rel=0.02)
    bad = dataclasses.replace(params.joints[3], friction_nm=-0.01)
    from dummyarm.errors import DummyarmError

    with pytest.raises(DummyarmError, match="negative friction"):
        dataclasses.replace(params, joints=(*params.joints[:3], bad, *params.joints[4:])).validate()

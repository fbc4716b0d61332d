"""The viz package against independent facts: closed-form compass geometry, the URDF's numbers and
numeric Pinocchio, read back from what is sent to meshcat and what is drawn by matplotlib."""

from __future__ import annotations

import base64
import dataclasses
import re
import sys
from pathlib import Path

import meshcat
import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from meshcat.path import Path as MeshcatPath
from PIL import Image

import viz
from gaitopt.model.robot import load_robot
from viz.animation import RecordingWindow, animate, build_scene, close, export_html

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_gaits import STEP_TIME, THETA_MAX, compass_feet, compass_gait  # noqa: E402

R = 1.0  # the fixture's leg length
L = 2 * R * np.sin(THETA_MAX)  # its step length
ROBOT_PATH = "/meshcat/gaitopt/robot"


@pytest.fixture(scope="module")
def gait():
    return compass_gait()


@pytest.fixture(scope="module")
def robot():
    return load_robot("compass")


def recorded(gait, robot, **kw) -> RecordingWindow:
    window = RecordingWindow()
    animate(gait, robot, meshcat.Visualizer(window=window), **kw)
    return window


def clips(window: RecordingWindow) -> dict[str, dict]:
    """path -> {"fps", "t" (key times in seconds of playback), "position", "quaternion" (x,y,z,w)}."""
    (command,) = window.of_type("set_animation")
    out = {}
    for anim in command["animations"]:
        clip = anim["clip"]
        tracks = {t["name"]: t["keys"] for t in clip["tracks"]}
        out[anim["path"]] = {
            "fps": clip["fps"],
            "frames": np.array([k["time"] for k in tracks[".position"]]),
            "position": np.array([k["value"] for k in tracks[".position"]]),
            "quaternion": np.array([k["value"] for k in tracks[".quaternion"]]),
        }
    return out


def points_of(command: dict) -> np.ndarray:
    """The N × 3 vertices of a recorded line object."""
    (geometry,) = command["object"]["geometries"]
    ext = geometry["data"]["attributes"]["position"]["array"]
    return np.frombuffer(ext.data, dtype=np.float32).reshape(-1, 3)


# --- the animation -----------------------------------------------------------------------------
def test_animation_pins_each_steps_stance_foot(gait, robot):
    """Step 0: foot_a stays at the origin; step 1: foot_b (now stance) at x = L; foot_a lands at 2L."""
    c = clips(recorded(gait, robot, steps=3))
    foot_a, foot_b = c[f"{ROBOT_PATH}/foot_a"], c[f"{ROBOT_PATH}/foot_b"]
    t = foot_a["frames"] / 30.0  # key frames are gait time × 30 fps (speed 1)
    step0, step1 = t < STEP_TIME - 1e-9, (t >= STEP_TIME - 1e-9) & (t <= 2 * STEP_TIME + 1e-9)
    assert step0.sum() >= 10 and step1.sum() >= 10
    np.testing.assert_allclose(foot_a["position"][step0], 0.0, atol=1e-5)
    np.testing.assert_allclose(
        foot_b["position"][step1], np.tile([L, 0, 0], (step1.sum(), 1)), atol=1e-5
    )
    # foot_a swings in step 1: it leaves x = 0 and lands at x = 2L, where step 2 pins it.
    at_2t = np.argmin(abs(t - 2 * STEP_TIME))
    np.testing.assert_allclose(foot_a["position"][at_2t], [2 * L, 0, 0], atol=1e-5)
    assert foot_a["position"][step1, 0].max() > L
    # The hip follows the closed form, shifted one step length per step.
    hip = c[f"{ROBOT_PATH}/hip"]["position"]
    k = np.minimum((t // STEP_TIME).astype(int), 2)
    expected, _, _ = compass_feet(t - k * STEP_TIME)
    np.testing.assert_allclose(hip[:, 0], expected[:, 0] + k * L, atol=1e-5)
    np.testing.assert_allclose(hip[:, 2], expected[:, 1], atol=1e-5)
    assert np.all(np.diff(hip[:, 0]) > 0), "the robot walks forward"


def test_animation_link_poses_match_pinocchio(gait, robot):
    """Every key of leg_b equals numeric FK on the relabelled closed-form configuration S^k q + kL."""
    c = clips(recorded(gait, robot, steps=2))
    leg_b = c[f"{ROBOT_PATH}/leg_b"]
    t = leg_b["frames"] / 30.0
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId("leg_b", pin.FrameType.BODY)
    for i, ti in enumerate(t):
        k = min(int(ti // STEP_TIME), 1)
        th = -THETA_MAX * np.cos(np.pi * (ti - k * STEP_TIME) / STEP_TIME)
        q = np.array([R * np.sin(th), R * np.cos(th), th, -th])
        if k == 1:
            q = np.array([q[0] + L, q[1], q[3], q[2]])  # the legs swap roles, one step ahead
        pin.framesForwardKinematics(model, data, q)
        pose = data.oMf[fid]
        np.testing.assert_allclose(leg_b["position"][i], pose.translation, atol=1e-5)
        x, y, z, w = leg_b["quaternion"][i]
        expected = pin.Quaternion(pose.rotation).coeffs()  # (x, y, z, w)
        assert abs(abs(np.dot([x, y, z, w], expected)) - 1) < 1e-8
        # and the URDF geometry: the foot is r below the leg frame's origin along its -z
        foot = pin.Quaternion(w, x, y, z).toRotationMatrix() @ [0, 0, -R] + leg_b["position"][i]
        np.testing.assert_allclose(foot, c[f"{ROBOT_PATH}/foot_b"]["position"][i], atol=1e-5)


def test_speed_scales_playback_not_the_keys(gait, robot):
    normal = clips(recorded(gait, robot, steps=4))
    fast = clips(recorded(gait, robot, steps=4, speed=2.0))
    path = f"{ROBOT_PATH}/hip"
    np.testing.assert_array_equal(normal[path]["frames"], fast[path]["frames"])
    assert normal[path]["frames"][-1] / normal[path]["fps"] == pytest.approx(4 * STEP_TIME)
    assert fast[path]["frames"][-1] / fast[path]["fps"] == pytest.approx(2 * STEP_TIME)


def test_scene_uses_urdf_visuals_ground_and_traces(gait, robot):
    window = recorded(gait, robot, steps=4)
    objects = {c["path"]: c for c in window.of_type("set_object")}
    transforms = {
        c["path"]: np.array(c["matrix"]).reshape(4, 4).T for c in window.of_type("set_transform")
    }
    # leg_a: the URDF's cylinder (radius 0.03, length r), centred r/2 down, its axis (three.js y) along z
    (geometry,) = objects[f"{ROBOT_PATH}/leg_a/visual_0"]["object"]["geometries"]
    assert geometry["type"] == "CylinderGeometry"
    assert geometry["height"] == pytest.approx(R) and geometry["radiusTop"] == pytest.approx(0.03)
    pose = transforms[f"{ROBOT_PATH}/leg_a/visual_0"]
    np.testing.assert_allclose(pose[:3, 3], [0, 0, -R / 2], atol=1e-12)
    np.testing.assert_allclose(pose[:3, :3] @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    (material,) = objects[f"{ROBOT_PATH}/leg_a/visual_0"]["object"]["materials"]
    assert material["color"] == (round(0.85 * 255) << 16) | (round(0.33 * 255) << 8) | round(
        0.1 * 255
    )
    # hip: the URDF's sphere; foot links have no visual and get the default joint ball
    (hip,) = objects[f"{ROBOT_PATH}/hip/visual_0"]["object"]["geometries"]
    assert hip["type"] == "SphereGeometry" and hip["radius"] == pytest.approx(0.06)
    assert f"{ROBOT_PATH}/foot_a/default/joint" in objects
    # ground: top face at z = 0, under the whole walk
    (box,) = objects["/meshcat/gaitopt/ground"]["object"]["geometries"]
    ground = transforms["/meshcat/gaitopt/ground"]
    assert ground[2, 3] + box["depth"] / 2 == pytest.approx(0.0)
    assert ground[0, 3] - box["width"] / 2 < -L and ground[0, 3] + box["width"] / 2 > 4 * L
    # traces: foot_a alternates stance (0, then 2L) and swing, ending at 4L; foot_b goes -L -> 3L
    foot_a = points_of(objects["/meshcat/gaitopt/traces/foot_a"])
    foot_b = points_of(objects["/meshcat/gaitopt/traces/foot_b"])
    np.testing.assert_allclose(foot_a[[0, -1]], [[0, 0, 0], [4 * L, 0, 0]], atol=1e-5)
    np.testing.assert_allclose(foot_b[[0, -1]], [[-L, 0, 0], [3 * L, 0, 0]], atol=1e-5)
    assert "/meshcat/gaitopt/traces/hip" in objects
    assert (
        not recorded(gait, robot, traces=False)
        .of_type("set_object")[-1]["path"]
        .startswith("/meshcat/gaitopt/traces")
    )
    # the animation loops forever by default
    (command,) = window.of_type("set_animation")
    assert command["options"] == {"play": True, "repetitions": float("inf")}


def test_five_link_scene_and_relabelling():
    """A second robot: torso box from its URDF, hip link drawn by default, knees swapped at step 1."""
    robot = load_robot("five_link")
    t = np.linspace(0, 0.5, 11)
    q = np.tile([0.0, 0.8, 0.1, 0.3, 0.2, -0.3, 0.6], (len(t), 1))
    q[:, 0] = 0.2 * t
    v = np.zeros_like(q)
    v[:, 0] = 0.2
    g5 = dataclasses.replace(
        compass_gait(), times=t, q=q, v=v, a=0 * q, u=np.zeros((11, 4)), lam=np.zeros((11, 2))
    )
    window = RecordingWindow()
    animation = build_scene(meshcat.Visualizer(window=window), g5, robot, steps=2)
    objects = {c["path"]: c for c in window.of_type("set_object")}
    (torso,) = objects[f"{ROBOT_PATH}/torso/visual_0"]["object"]["geometries"]
    assert (torso["width"], torso["height"], torso["depth"]) == pytest.approx((0.08, 0.12, 0.625))
    assert f"{ROBOT_PATH}/hip/default/joint" in objects
    # at step 1 the physical knee_a takes knee_b's value (0.6): its shank's pitch is hip+knee rotation
    clip = animation.clips[MeshcatPath(("meshcat", "gaitopt", "robot", "shank_a"))]
    x, y, z, w = clip.tracks["quaternion"].values[-1]
    pitch = 2 * np.arctan2(y, w)
    assert pitch == pytest.approx(0.1 + (-0.3) + 0.6)


# --- HTML and show -----------------------------------------------------------------------------
def decoded_commands(html: str) -> list[dict]:
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def test_exported_html_is_self_contained_and_holds_the_walk(gait, robot, tmp_path):
    out = export_html(gait, robot, tmp_path / "walk.html", steps=2)
    html = out.read_text()
    assert not re.search(r"<script[^>]*\bsrc\s*=", html, re.IGNORECASE), "no external scripts"
    assert "MeshCat.Viewer" in html
    assert out.stat().st_size < 1.5e6, "≈ 0.85 MB of meshcat viewer plus the scene"
    commands = decoded_commands(html)
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    paths = {a["path"] for a in animation["animations"]}
    assert {f"{ROBOT_PATH}/{link}" for link in ("hip", "leg_a", "leg_b")} <= paths
    (foot_a,) = [a for a in animation["animations"] if a["path"] == f"{ROBOT_PATH}/foot_a"]
    keys = foot_a["clip"]["tracks"][0]["keys"]
    assert len(keys) == 2 * 18 + 1  # two steps of 0.6 s at 30 fps, shared instant once
    np.testing.assert_allclose(keys[0]["value"], [0, 0, 0], atol=1e-5)
    np.testing.assert_allclose(keys[-1]["value"], [2 * L, 0, 0], atol=1e-5)
    assert any(c["type"] == "set_object" and c["path"].endswith("leg_a/visual_0") for c in commands)


def test_show_loads_the_robot_named_by_the_file(tmp_path, capsys):
    gait = compass_gait(leg_length=1.2)
    path = gait.save(tmp_path / "step.gait.npz")
    out = viz.show(path, html=tmp_path / "out.html")
    assert out.is_file() and "wrote" in capsys.readouterr().out
    (anim,) = [c for c in decoded_commands(out.read_text()) if c["type"] == "set_animation"]
    (leg,) = [a for a in anim["animations"] if a["path"] == f"{ROBOT_PATH}/leg_a"]
    (foot,) = [a for a in anim["animations"] if a["path"] == f"{ROBOT_PATH}/foot_a"]
    hip_z = leg["clip"]["tracks"][0]["keys"][0]["value"][2]
    assert hip_z - foot["clip"]["tracks"][0]["keys"][0]["value"][2] == pytest.approx(
        1.2 * np.cos(THETA_MAX), abs=1e-5
    ), "the 1.2 m leg of the file's robot_parameters, not the default 1 m"


def test_show_serves_on_localhost_without_opening_a_browser(gait, monkeypatch):
    opened = []
    monkeypatch.setattr("webbrowser.open", lambda *a, **k: opened.append(a))
    vis = viz.show(gait, open_browser=False)
    try:
        assert vis.url().startswith("http://127.0.0.1:")
        assert vis.window.server_proc.poll() is None
    finally:
        close(vis)
    assert vis.window.server_proc.poll() is not None and opened == []


# --- the snapshot figure -----------------------------------------------------------------------
def test_snapshot_lines_are_the_legs_at_even_instants(gait, robot, tmp_path):
    n = 6
    fig = viz.snapshot_figure(gait, robot, n=n, path=tmp_path / "s.png", figsize=(6, 4), dpi=100)
    assert Image.open(tmp_path / "s.png").size == (600, 400)
    (ax,) = fig.axes
    by_gid = {line.get_gid(): line for line in ax.lines}
    hip, foot_a, foot_b = compass_feet(np.linspace(0, STEP_TIME, n))
    alphas = []
    for i in range(n):
        for leg, foot in (("leg_a", foot_a), ("leg_b", foot_b)):
            xy = np.asarray(by_gid[f"link:{leg}:{i}"].get_xydata())
            np.testing.assert_allclose(xy, [hip[i], foot[i]], atol=1e-5)
        alphas.append(by_gid[f"link:leg_a:{i}"].get_alpha())
    assert np.all(np.diff(alphas) > 0) and alphas[-1] == pytest.approx(1.0)
    swing = np.asarray(by_gid["swing_path"].get_xydata())
    np.testing.assert_allclose(swing[[0, -1]], [[-L, 0], [L, 0]], atol=1e-6)
    assert np.allclose(by_gid["ground"].get_ydata(), 0.0)


def test_snapshot_svg_and_projections(gait, robot, tmp_path):
    viz.snapshot_figure(gait, robot, n=3, path=tmp_path / "s.svg")
    svg = (tmp_path / "s.svg").read_text()
    assert svg.lstrip().startswith("<?xml") and 'id="swing_path"' in svg
    front = viz.snapshot_figure(gait, robot, n=3, projection="yz")
    xy = np.asarray(
        [line.get_xydata() for line in front.axes[0].lines if "link" in str(line.get_gid())]
    )
    np.testing.assert_allclose(xy[..., 0], 0.0, atol=1e-12)  # a planar robot has y = 0
    with pytest.raises(ValueError, match="projection"):
        viz.snapshot_figure(gait, robot, projection="zx")
    with pytest.raises(ValueError, match="png or .svg"):
        viz.snapshot_figure(gait, robot, path=tmp_path / "s.jpg")


def test_a_3d_snapshot_has_side_front_and_top_views_that_show_a_tilted_base():
    """A free-flyer rolled 30 degrees about x mid-step: its up-line leans 30 degrees in the front
    view (y-z) and stands upright in the side view (x-z); a planar robot keeps one panel."""
    from synthetic_gaits import tilted_gait

    core = load_robot("core_biped")
    fig = viz.snapshot_figure(tilted_gait(core, np.radians(30.0), 0.0), core, n=3)
    side, front, top = fig.axes
    assert [ax.get_title() for ax in fig.axes] == ["side (x-z)", "front (y-z)", "top (x-y)"]

    def up(ax) -> np.ndarray:
        (line,) = [line for line in ax.lines if line.get_gid() == "base_up:1"]  # t = T/2
        xy = np.asarray(line.get_xydata())
        return xy[1] - xy[0]

    dy, dz = up(front)
    assert np.degrees(np.arctan2(-dy, dz)) == pytest.approx(
        30.0, abs=1e-9
    )  # R_x(a) z = (0, -sin a, cos a)
    dx, dz = up(side)
    assert dx == pytest.approx(0.0, abs=1e-12) and dz > 0
    assert {"ground"} <= {line.get_gid() for line in front.lines}
    assert "ground" not in {line.get_gid() for line in top.lines}  # no vertical axis there


# --- the result plots --------------------------------------------------------------------------
def test_result_plots_show_limits_and_impact(gait, robot, tmp_path):
    fig = viz.result_plots(gait, robot, path=tmp_path / "p.png")
    assert Image.open(tmp_path / "p.png").format == "PNG"
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels == [
        "torque [N m]",
        "joint position [rad]",
        "joint velocity [rad/s]",
        "base [m, m/s]",
        "ground force [N]",
    ]
    torque, position, velocity, _, force = fig.axes
    limits = sorted(
        line.get_ydata()[0] for line in torque.lines if line.get_gid() == "torque_limit"
    )
    assert limits == [-50.0, 50.0]
    (hip_b,) = [line for line in torque.lines if line.get_label() == "hip_b"]
    np.testing.assert_array_equal(hip_b.get_ydata(), 0.0)
    (hip_a,) = [line for line in position.lines if line.get_label() == "hip_a"]
    np.testing.assert_allclose(hip_a.get_ydata(), gait.coordinate("hip_a"))
    weight = 2 * 5.0 * 9.81
    bounds = sorted(
        line.get_ydata()[0] for line in force.lines if line.get_gid() == "friction_bound"
    )
    assert bounds == pytest.approx([-0.7 * weight, 0.7 * weight])
    (normal,) = [line for line in force.lines if "normal" in line.get_label()]
    np.testing.assert_allclose(normal.get_ydata(), weight)
    for ax in fig.axes:
        (impact,) = [line for line in ax.lines if line.get_gid() == "impact"]
        assert impact.get_xdata()[0] == pytest.approx(STEP_TIME)
    assert velocity.lines  # the joint velocities

"""The jump animation renders off-screen (no display): frame count and size, equal axis scales, slack cables
dashed and taut ones coloured by tension, the still strip; bad paths and windows are refused."""

import numpy as np
import pytest

from el_tensegrity.animation import _Scene, animate, check_animation_path, ffmpeg_available, frame_times, still_frames
from el_tensegrity.scenarios import JumpTrajectory
from el_tensegrity.topology import prism


def synthetic_jump():
    """A 3-leg prism thrown straight up (COM parabola, 1.0 m/s) over 0.2 s, its legs bent at the joints, the
    cables with a tension profile and cable 0 slack in the second half; torques ramping on all three legs."""
    topo = prism(legs=True)
    t = np.linspace(0.0, 0.2, 201)
    lift = np.maximum(0.0, 1.0 * t - 4.905 * t ** 2)
    X = topo.nodes[None, :, :] + np.outer(lift, [0, 0, 1])[:, None, :]
    N, n = len(t), topo.n_nodes
    legs = np.array(topo.legs)
    mid = 0.5 * (X[:, legs[:, 0]] + X[:, legs[:, 1]])
    J = mid + 0.02 * np.array([[np.cos(a), np.sin(a), 0.0] for a in (0.0, 2.1, 4.2)])[None]
    q = np.concatenate([X.reshape(N, -1), J.reshape(N, -1)], axis=1)
    tension = np.outer(1.0 + t, 10.0 + np.arange(topo.n_cables))
    taut = np.ones_like(tension)
    taut[t > 0.1, 0] = 0.0
    tension[t > 0.1, 0] = 0.0
    u = np.outer(np.minimum(t / 0.05, 1.0) * 5.0, np.ones(3))
    zeros = np.zeros(N)
    com = q[:, :3 * n].reshape(N, n, 3).mean(axis=1)
    meta = {"protocol": {"release_time_s": 0.0, "kind": "standard"},
            "metrics": {"took_off": True, "apex_rise_m": 0.051, "clearance_m": 0.05, "flight_time_s": None}}
    return JumpTrajectory(
        t=t, q=q, v=np.zeros_like(q), u=u, com=com, com_vel=np.gradient(com, t, axis=0),
        joint_angles=np.full((N, 3), 2.5), joints=J, cable_tension=tension, cable_taut=taut,
        energy={"kinetic": zeros}, dissipated={"friction": zeros}, motor_work=np.zeros((N, 3)),
        power_residual=zeros, legs=legs, bars=np.zeros((0, 2), int), cables=np.array(topo.cables), n_end=n,
        node_labels=tuple(topo.short_node_labels), leg_labels=tuple(topo.leg_labels), meta=meta)


@pytest.fixture(autouse=True)
def no_display(monkeypatch):
    for var in ("DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(var, raising=False)


def test_gif_has_the_frames_and_the_size_asked_for(tmp_path):
    from PIL import Image, ImageChops

    path = tmp_path / "jump.gif"
    info = animate(synthetic_jump(), path, fps=10, speed=0.5, window=(0.0, 0.2), size=(6.0, 4.8), dpi=80,
                   progress=False)
    assert info["frames"] == 5 and info["size_px"] == [480, 384] and info["writer"] == "pillow"
    with Image.open(path) as im:
        assert im.n_frames == 5 and im.size == (480, 384)
        im.seek(0)
        first = im.convert("RGB")
        im.seek(4)
        last = im.convert("RGB")
    assert ImageChops.difference(first, last).getbbox() is not None  # the robot moved between the frames
    assert not list(tmp_path.glob(".jump.gif.*"))  # the atomic write left no temporary file


def test_frames_have_equal_axis_scales_and_tension_coloured_cables():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    traj = synthetic_jump()
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    times = frame_times(traj, 10, 0.5, (0.0, 0.2))
    sc = _Scene(fig, ax, traj, times)
    ranges = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
    aspect = np.asarray(ax.get_box_aspect())
    np.testing.assert_allclose(aspect / aspect[0], ranges / ranges[0], rtol=1e-12)  # 1 m = 1 m on every axis
    assert ax.get_zlim()[0] <= 0.0  # the ground plane is in view
    sc.draw(0.05)
    assert all(ln.get_linestyle() == "-" for ln in sc.cables)
    c_lo, c_hi = sc.cables[1].get_color(), sc.cables[-1].get_color()
    assert c_lo != c_hi  # colour by tension: 11 N vs 33 N
    sc.draw(0.15)
    assert sc.cables[0].get_linestyle() != "-" and sc.cables[1].get_linestyle() == "-"  # slack: dashed


def test_still_strip(tmp_path):
    from PIL import Image

    path = still_frames(synthetic_jump(), tmp_path / "strip.png", times=[0.0, 0.1, 0.2], size_per_frame=(2.0, 2.5),
                        dpi=50)
    with Image.open(path) as im:
        assert im.size == (300, 125)


def test_bad_paths_and_windows_are_refused(tmp_path):
    traj = synthetic_jump()
    with pytest.raises(ValueError, match=r"jump\.avi' is not allowed: the suffix must be \.gif or \.mp4"):
        check_animation_path(tmp_path / "jump.avi")
    if not ffmpeg_available():
        with pytest.raises(ValueError, match="MP4 needs ffmpeg"):
            animate(traj, tmp_path / "jump.mp4", progress=False)
    with pytest.raises(ValueError, match="window"):
        frame_times(traj, window=(0.1, 0.5))
    with pytest.raises(ValueError, match="speed = 0 is not allowed"):
        frame_times(traj, speed=0)
    assert frame_times(traj, 20, 0.25)[0] == 0.0  # default window: from the release (t = 0 here) to the end
    with pytest.raises(ValueError, match="max_frames = 1 is not allowed"):
        frame_times(traj, max_frames=1)
    capped = frame_times(traj, 20, 0.01, max_frames=9)  # 401 frames asked for: 9, equally spaced, end to end
    assert capped.size == 9 and capped[0] == 0.0 and capped[-1] == pytest.approx(0.2)

"""The Python module: arrays without copies, errors as exceptions, the GIL released, exports."""
import json
import threading
import time

import numpy as np
import pytest

import sabiom


@pytest.fixture(scope="module")
def tissue():
    return sabiom.build_tissue(sabiom.default_face(), level=0)


@pytest.fixture(scope="module")
def rig(tissue):
    return sabiom.default_rig(tissue)


@pytest.fixture(scope="module")
def sim(tissue, rig):
    return sabiom.Simulator(tissue, rig, time_step_s=0.02, tolerance_n=1e-3)


def test_arrays_are_views(tissue, sim):
    assert tissue.rest.shape == (tissue.num_nodes, 3)
    assert tissue.rest.base is not None and not tissue.rest.flags.writeable
    assert tissue.triangles.shape[1] == 3 and tissue.triangles.max() < tissue.n
    state = sim.rest_state()
    x = state.x
    assert x.shape == (tissue.num_nodes, 3) and x.flags.writeable
    x[5, 1] += 1e-3
    assert state.x[5, 1] == x[5, 1], "State.x is a view, not a copy"
    assert np.shares_memory(state.x, x)


def test_step_moves_the_smile_corner(tissue, rig, sim):
    state = sim.rest_state()
    rest = state.x.copy()
    a = rig.activation({"zygomaticus_major.L": 0.8})
    for _ in range(10):
        sim.step(state, a)
    assert state.time_s == pytest.approx(0.2)
    assert state.x[291, 1] - rest[291, 1] > 5e-4
    m = sabiom.measure(tissue, rest, state.x)
    assert m["corner_left"]["d_mm"][1] > 0.5
    assert m["corner_left"]["norm_mm"] > m["corner_right"]["norm_mm"]


def test_render_is_an_image(tissue):
    img = sabiom.render(tissue, tissue.rest, width=96, height=80)
    assert img.shape == (80, 96, 4) and img.dtype == np.uint8
    assert len(np.unique(img.reshape(-1, 4), axis=0)) > 20


def test_bad_face_file(tmp_path):
    bad = tmp_path / "broken.obj"
    bad.write_text("v 0 0 0\nf 1 2 3\n")
    with pytest.raises(sabiom.Error, match="broken.obj"):
        sabiom.load_face(str(bad))
    with pytest.raises(sabiom.Error, match="nosuch.obj"):
        sabiom.load_face(str(tmp_path / "nosuch.obj"))


def test_unknown_muscle(rig):
    with pytest.raises(sabiom.Error, match="nosuch_muscle"):
        rig.resolve("nosuch_muscle")
    with pytest.raises(sabiom.Error, match="nosuch_muscle"):
        rig.activation({"nosuch_muscle": 0.5})


def test_bad_expression_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "sabiom-expression", "name": "bad",
                               "activations": {"zygomaticus_major": "lots"}}))
    with pytest.raises(sabiom.Error, match="bad.json"):
        sabiom.load_expression(str(bad))


def test_activation_outside_0_1(rig, sim):
    state = sim.rest_state()
    a = rig.activation({"zygomaticus_major.L": 1.5})
    with pytest.raises(sabiom.Error, match=r"zygomaticus_major.L: activation 1.5 outside \[0, 1\]"):
        sim.step(state, a)
    with pytest.raises(sabiom.Error, match="activation"):
        sim.step(state, [0.0])


def test_long_solves_release_the_gil(rig, sim):
    # While a static solve runs in a thread, this thread keeps running Python: no pause in its
    # loop comes near the solve's length (holding the GIL would stall it for all of it).
    a = rig.activation({"zygomaticus_major": 1.0, "risorius": 0.5})
    done = threading.Event()
    took = []

    def solve():
        t0 = time.perf_counter()
        sim.static_pose(a)
        took.append(time.perf_counter() - t0)
        done.set()

    t = threading.Thread(target=solve)
    last = time.perf_counter()
    longest = 0.0
    t.start()
    while not done.is_set():
        now = time.perf_counter()
        longest = max(longest, now - last)
        last = now
    t.join()
    assert took[0] > 0.05, "a solve long enough to tell"
    assert longest < took[0] / 2


def test_exports(tmp_path, tissue, rig, sim):
    rest = tissue.rest
    apex = sim.static_pose(rig.activation({"zygomaticus_major": 1.0})).x.copy()
    files = sabiom.export_face(str(tmp_path), tissue, {"smile": apex},
                               frames={"smile": [rest, apex]}, fps=10)
    assert [f.split("/")[-1] for f in files] == ["face.glb", "neutral.obj", "smile.pc2"]
    frames = sabiom.read_pc2(str(tmp_path / "smile.pc2"))
    assert len(frames) == 2
    np.testing.assert_allclose(frames[1], sabiom.skin_positions(tissue, apex), atol=1e-6)
    obj = (tmp_path / "neutral.obj").read_text()
    assert "\nvt " in obj and "\nvn " in obj
    with pytest.raises(sabiom.Error, match="rows"):
        sabiom.export_face(str(tmp_path), tissue, {"smile": apex[:10]})


def test_version_is_the_projects():
    parts = sabiom.__version__.split(".")
    assert len(parts) == 3 and all(p.isdigit() for p in parts), sabiom.__version__

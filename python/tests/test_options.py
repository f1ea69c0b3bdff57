"""DynamicsOptions and TissueOptions from Python, Simulator(options=...) and play()."""
import pathlib
import re

import numpy as np
import pytest

import sabiom

ROOT = pathlib.Path(__file__).resolve().parents[2]
STRUCTS = [
    (sabiom.DynamicsOptions, "include/sabiom/physics/model.hpp", "DynamicsOptions"),
    (sabiom.TissueOptions, "include/sabiom/tissue/tissue.hpp", "TissueOptions"),
    (sabiom.RenderOptions, "include/sabiom/render/render.hpp", "RenderOptions"),
    (sabiom.Camera, "include/sabiom/render/render.hpp", "Camera"),
]


@pytest.fixture(scope="module")
def face():
    return sabiom.default_face()


@pytest.fixture(scope="module")
def tissue(face):
    return sabiom.build_tissue(face, level=0)


@pytest.fixture(scope="module")
def rig(tissue):
    return sabiom.default_rig(tissue)


@pytest.fixture(scope="module")
def joy(rig):
    return sabiom.Timeline(rig, sabiom.load_expression("joy"))


def split_top(decl):
    """The comma-separated parts of a declaration, ignoring commas inside <>, () and {}."""
    parts, depth, cur = [], 0, ""
    for ch in decl:
        depth += ch in "<({"
        depth -= ch in ">)}"
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    return parts + [cur]


def header_fields(header, struct):
    """The field names of a C++ struct, in order, from its header."""
    text = (ROOT / header).read_text()
    body = text[text.index("struct %s {" % struct):]
    body = body[body.index("{") + 1:body.index("\n};")]
    names = []
    for line in body.split("\n"):
        decl = line.split("//")[0].strip()
        if not decl.endswith(";") or "(" in decl.split("=")[0]:
            continue
        parts = split_top(decl[:-1])
        names.append(parts[0].split("=")[0].split()[-1])
        names += [p.split("=")[0].strip() for p in parts[1:]]
    return names


def other_value(cls, name, value):
    """A valid value of the field's type that differs from `value`."""
    if name in cls.choices:
        return next(c for c in cls.choices[name] if c != value)
    if name == "layers":
        return "skin,bone"
    if name == "camera":
        return sabiom.Camera(eye=(0.0, 0.1, 0.6), fov_y_deg=30.0)
    if isinstance(value, str):
        return value + " changed"
    if isinstance(value, tuple):  # a colour (0-255) or a point
        return tuple(255 - c if isinstance(c, int) else c + 1.0 for c in value)
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 3
    if isinstance(value, float):
        return value * 2 + 0.25
    if isinstance(value, list):
        return value[:1]
    raise AssertionError("no other value for %s = %r" % (name, value))


@pytest.mark.parametrize("cls,header,struct", STRUCTS)
def test_every_field_of_the_header_is_bound(cls, header, struct):
    assert list(cls.fields) == header_fields(header, struct)
    for name in cls.fields:
        doc = getattr(cls, name).__doc__
        assert doc and len(doc) > 5, name


@pytest.mark.parametrize("cls,header,struct", STRUCTS)
def test_every_field_round_trips(cls, header, struct):
    defaults = cls()
    assert repr(defaults) == cls.__name__ + "()"
    for name in cls.fields:
        value = other_value(cls, name, getattr(defaults, name))
        o = cls()
        setattr(o, name, value)
        assert getattr(o, name) == value, name
        assert o != defaults and o.copy() == o, name
        by_keyword = cls(**{name: value})
        assert by_keyword == o, name
        assert repr(by_keyword) == "%s(%s=%r)" % (cls.__name__, name, value)


def test_keywords_and_types_are_checked():
    with pytest.raises(TypeError, match="unexpected keyword argument 'time_step'"):
        sabiom.DynamicsOptions(time_step=0.01)
    with pytest.raises(TypeError, match="threads"):
        sabiom.DynamicsOptions(threads=1.5)
    with pytest.raises(TypeError):
        sabiom.TissueOptions().fat_fraction = "a lot"
    with pytest.raises(sabiom.Error, match=r"DynamicsOptions.integrator: unknown value 'euler'"):
        sabiom.DynamicsOptions(integrator="euler")
    o = sabiom.DynamicsOptions(integrator="rk4", time_step_s=1e-3)
    assert o.integrator == "rk4" and repr(o) == "DynamicsOptions(integrator='rk4', time_step_s=0.001)"
    assert sabiom.TissueOptions.choices["scheme"] == ("butterfly", "loop")


def test_invalid_values_raise_with_the_field(face, tissue, rig, joy):
    bad = [("time_step_s", -0.01), ("volume_modulus_pa", -1.0), ("newton_tolerance_n", 0.0)]
    for name, value in bad:
        with pytest.raises(sabiom.Error, match="dynamics option %s = " % name):
            sabiom.Simulator(tissue, rig, options=sabiom.DynamicsOptions(**{name: value}))
    with pytest.raises(sabiom.Error, match="time_step_s"):
        sabiom.Simulator(tissue, rig, time_step_s=-1.0)
    with pytest.raises(sabiom.Error, match="lip_tie_factor"):
        sabiom.play(tissue, rig, joy, duration_s=0.1, options=sabiom.DynamicsOptions(lip_tie_factor=-1))
    for name in ("muscle_young_modulus_pa", "fat_young_modulus_pa", "density_kg_m3"):
        with pytest.raises(sabiom.Error, match=name):
            sabiom.build_tissue(face, options=sabiom.TissueOptions(**{name: 0.0}))


def test_simulator_keywords_and_options(tissue, rig):
    old = sabiom.Simulator(tissue, rig, time_step_s=0.02, tolerance_n=1e-3, max_iterations=50)
    o = old.options
    assert (o.time_step_s, o.newton_tolerance_n, o.newton_max_iterations) == (0.02, 1e-3, 50)
    assert o.integrator == "backward-euler" and o.threads == 1
    positional = sabiom.Simulator(tissue, rig, "backward-euler", 0.025)
    assert positional.time_step_s == 0.025 and positional.options.newton_tolerance_n == 1e-5
    # The keywords given win over the options' fields; the other fields are the options'.
    opts = sabiom.DynamicsOptions(time_step_s=0.05, mass_damping_per_s=12.0, system_matrix="tangent")
    both = sabiom.Simulator(tissue, rig, options=opts, time_step_s=0.02, integrator="static")
    o = both.options
    assert (o.time_step_s, o.integrator, o.mass_damping_per_s, o.system_matrix) == (
        0.02, "static", 12.0, "tangent")
    assert sabiom.Simulator(tissue, rig).options == sabiom.DynamicsOptions()


def test_build_tissue_options(face, tissue):
    assert sabiom.build_tissue(face, options=sabiom.TissueOptions()).level == 0
    thin = sabiom.build_tissue(face, level=0, options=sabiom.TissueOptions(
        subdivision_level=2, fat_fraction=0.3))
    assert thin.level == 0 and thin.num_nodes == tissue.num_nodes
    skin, fascia = slice(0, tissue.n), slice(tissue.n, 2 * tissue.n)
    np.testing.assert_array_equal(thin.rest[skin], tissue.rest[skin])
    assert np.abs(thin.rest[fascia] - tissue.rest[fascia]).max() > 1e-4


def corner_after(tissue, rig, steps, **options):
    sim = sabiom.Simulator(tissue, rig, options=sabiom.DynamicsOptions(**options))
    state = sim.rest_state()
    a = rig.activation({"zygomaticus_major.L": 0.8})
    for _ in range(steps):
        sim.step(state, a)
    return state.x[291] - tissue.rest[291], state


def test_a_changed_option_changes_the_result(face, tissue, rig):
    # A softer muscle or fat layer lets the smile's pull move the corner further.
    d_default, _ = corner_after(tissue, rig, 8, time_step_s=0.02)
    for name in ("muscle_young_modulus_pa", "fat_young_modulus_pa"):
        soft = sabiom.build_tissue(face, options=sabiom.TissueOptions(**{name: 5e3}))
        d_soft, _ = corner_after(soft, sabiom.default_rig(soft), 8, time_step_s=0.02)
        assert np.linalg.norm(d_soft) > np.linalg.norm(d_default) * 1.05, name
    # A stiffer restoration holds it back.
    d_held, _ = corner_after(tissue, rig, 8, time_step_s=0.02, restoration_per_kg=400.0)
    assert np.linalg.norm(d_held) < np.linalg.norm(d_default) * 0.995
    # A larger step: the same time, another state.
    _, s_small = corner_after(tissue, rig, 8, time_step_s=0.02)
    _, s_large = corner_after(tissue, rig, 4, time_step_s=0.04)
    assert s_large.time_s == pytest.approx(s_small.time_s)
    assert np.abs(s_large.x - s_small.x).max() > 1e-6


def test_play_returns_arrays_that_match_stepping_by_hand(tissue, rig, joy):
    options = sabiom.DynamicsOptions(time_step_s=0.02)
    played = sabiom.Simulator(tissue, rig, options=options).play(joy, duration_s=0.12, fps=25)
    frames, nodes, muscles = 4, tissue.num_nodes, len(rig.names)
    assert played["x"].shape == (frames, nodes, 3) and played["x"].dtype == np.float64
    assert played["t_s"].shape == (frames,) and played["activation"].shape == (frames, muscles)
    assert played["steps"] == 6 and played["time_step_s"] == 0.02

    sim = sabiom.Simulator(tissue, rig, options=options)
    state = sim.rest_state()
    x, t, a = [state.x.copy()], [state.time_s], [joy.at(0.0)]
    for _ in range(frames - 1):
        for _ in range(2):  # the frame interval 0.04 s over 0.02 s steps
            sim.step(state, joy.at(state.time_s + 0.5 * 0.02))
        x.append(state.x.copy())
        t.append(state.time_s)
        a.append(joy.at(state.time_s))
    np.testing.assert_array_equal(played["x"], np.array(x))
    np.testing.assert_array_equal(played["t_s"], np.array(t))
    np.testing.assert_array_equal(played["activation"], np.array(a))
    np.testing.assert_array_equal(played["final_state"].x, state.x)
    assert np.abs(played["x"][-1] - played["x"][0]).max() > 1e-5, "joy moves the face"

    # play with a simulator of its own: dt_s divides the frame interval, the same steps.
    own = sabiom.play(tissue, rig, joy, duration_s=0.12, fps=25, options=options, dt_s=0.02,
                      skin_only=True)
    assert own["x"].shape == (frames, tissue.n, 3)
    np.testing.assert_array_equal(own["x"], played["x"][:, :tissue.n])
    assert set(own["apex"]) >= {"corner_left", "width_change_mm"}


def test_render_options(tissue):
    o = sabiom.RenderOptions(width=64, height=48, background=(0, 0, 0, 255), lighting=False)
    img = sabiom.render(tissue, tissue.rest, options=o)
    assert img.shape == (48, 64, 4) and tuple(img[0, 0]) == (0, 0, 0, 255)
    assert sabiom.render(tissue, tissue.rest, width=40, options=o).shape == (48, 40, 4)
    with pytest.raises(sabiom.Error, match="RenderOptions.background: 300 outside 0-255"):
        sabiom.RenderOptions(background=(300, 0, 0, 255))
    with pytest.raises(sabiom.Error, match="layer 'skull'"):
        sabiom.RenderOptions(layers="skin,skull")
    with pytest.raises(sabiom.Error, match="image size"):
        sabiom.render(tissue, tissue.rest, options=sabiom.RenderOptions(width=0))

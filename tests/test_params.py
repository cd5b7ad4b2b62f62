import dataclasses

import pytest

from leather_warp.params import (
    LeatherParams,
    NormalConvention,
    ParamError,
    load_config,
    load_preset,
    parse_assignment,
    preset_descriptions,
    preset_names,
    resolve,
)

# docs/method.md, "The paper's parameter sets (section 5)"
PAPER = {
    "paper-5.2": dict(cap=1.5, k=0.1, alpha=2.3, beta=0.03, n=5, blobs=10, radius=0.1, w=0.05),
    "paper-5.3a": dict(cap=1.5, k=0.1, alpha=1.3, beta=0.06, n=5, blobs=10, radius=0.1, w=0.1),
    "paper-5.3b": dict(cap=1.5, k=0.1, alpha=2.3, beta=0.01, n=7, blobs=25, radius=0.1, w=0.05),
    "paper-5.4": dict(cap=1.7, k=0.1, alpha=2.3, beta=0.03, n=5, blobs=10, radius=0.1, w=0.05),
}


def test_presets_are_shipped_with_descriptions():
    assert set(preset_names()) >= {"default", *PAPER}
    for name, text in preset_descriptions().items():
        assert text and "\n" not in text, name


def test_default_preset_is_the_dataclass_default():
    assert load_preset("default") == LeatherParams()


@pytest.mark.parametrize("name", sorted(PAPER))
def test_paper_presets_carry_the_paper_values(name):
    p, ref = load_preset(name), PAPER[name]
    assert (p.mesh.side, p.mesh.jitter) == (140, 0.1)
    assert p.growth.area_cap == ref["cap"] and p.growth.spring_stiffness == ref["k"]
    assert (p.crista.alpha, p.crista.height, p.crista.exponent) == (ref["alpha"], ref["beta"], ref["n"])
    assert (p.dent.count, p.dent.radius, p.sulcus.width) == (ref["blobs"], ref["radius"], ref["w"])


@pytest.mark.parametrize(
    "key, value, expected",
    [
        ("crista.alpha", 7.0, "crista.alpha = 7.0 is out of range: allowed 0.5 <= alpha <= 3.0"),
        ("growth.area_cap", 1.0, "growth.area_cap = 1.0 is out of range: allowed 1.0 < area_cap <= 4.0"),
        ("mesh.side", 2.5, "mesh.side = 2.5 is not an integer"),
        ("sulcus.width", "wide", "sulcus.width = 'wide' is not a number"),
        ("mesh.border", "round", "mesh.border = 'round' is not allowed: one of 'periodic', 'free', 'clamped'"),
        ("maps.normal_bits", 12, "maps.normal_bits = 12 is not allowed: one of 8, 16"),
        ("dent.count", True, "dent.count = True is not an integer"),
        ("seed", -1, "seed = -1 is out of range"),
    ],
)
def test_bad_values_give_one_line_naming_field_value_and_range(key, value, expected):
    with pytest.raises(ParamError) as info:
        LeatherParams().replace({key: value})
    msg = str(info.value)
    assert msg.startswith(expected)
    assert "\n" not in msg


def test_unknown_keys_are_rejected():
    with pytest.raises(ParamError, match=r"crista.alfa is not a parameter: allowed alpha, cells, exponent, height, merge"):
        LeatherParams().replace({"crista.alfa": 2.0})
    with pytest.raises(ParamError, match="colour is not a parameter section"):
        LeatherParams.from_dict({"colour": {"r": 1}})


def test_params_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        LeatherParams().crista.alpha = 1.0  # type: ignore[misc]


def test_toml_round_trip_is_exact(tmp_path):
    p = load_preset("paper-5.3a").replace({"seed": 12345, "maps.normal_convention": "directx"})
    path = tmp_path / "params.toml"
    path.write_text(p.to_toml())
    q = load_config(path)
    assert q == p
    assert q.maps.normal_convention is NormalConvention.DIRECTX


def test_resolution_order_preset_then_config_then_overrides(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[crista]\nalpha = 1.5\nheight = 0.2\n")
    p = resolve(preset="paper-5.2", config=cfg, overrides={"crista.height": 0.3})
    assert p.crista.alpha == 1.5  # config over preset
    assert p.crista.height == 0.3  # override over config
    assert p.mesh.side == 140  # untouched preset value


def test_parse_assignment_reads_toml_values_and_bare_words():
    assert parse_assignment("crista.alpha=1.3") == ("crista.alpha", 1.3)
    assert parse_assignment("dent.count = 4") == ("dent.count", 4)
    assert parse_assignment("mesh.border=free") == ("mesh.border", "free")
    with pytest.raises(ParamError, match="is not of the form"):
        parse_assignment("crista.alpha")


def test_unknown_preset_lists_the_known_ones():
    with pytest.raises(ParamError, match="preset = 'suede' is not known: allowed aged, dashboard-emboss, default, nappa, paper-5.2"):
        load_preset("suede")


def test_malformed_config_is_one_clear_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[crista\nalpha = 1")
    with pytest.raises(ParamError, match="is not valid TOML"):
        load_config(bad)
    with pytest.raises(ParamError, match="cannot be read"):
        load_config(tmp_path / "missing.toml")


@pytest.mark.parametrize("overrides, shown", [({"dent.count": 1e308}, "1e+308"), ({"seed": 10**40}, "1e+40"),
                                              ({"dent.count": 10**400}, "an integer of 401 digits")])
def test_huge_numbers_are_shown_short(overrides, shown):
    with pytest.raises(ParamError) as info:
        resolve(overrides=overrides)
    assert shown in str(info.value) and len(str(info.value)) < 120


def test_a_description_must_be_text():
    with pytest.raises(ParamError, match="description = .* must be a line of text"):
        LeatherParams.from_dict({"description": {"unknown": 1}})


def test_the_python_api_refuses_plausible_mistakes_in_one_line(monkeypatch):
    """A dict or a preset name for generate(), the whole LeatherParams for GrowthSolver, a bad step
    count, a growth_axis of the wrong shape, a map too big for memory (before: a MemoryError from
    NumPy after the growth, or AttributeErrors from deep inside); seed 7.0 as 7, as every integer
    field takes it."""
    import importlib

    import numpy as np

    from leather_warp import generate
    from leather_warp.growth import GrowthSolver
    from leather_warp.mesh import build_mesh

    G = importlib.import_module("leather_warp.generate")
    for bad in ({"crista.alpha": 2}, "default"):
        with pytest.raises(TypeError, match=r"is a (dict|str): allowed a LeatherParams"):
            generate(bad)
    monkeypatch.setattr(G, "available_memory", lambda: 2**30)
    with pytest.raises(ParamError, match=r"^maps.size = 65536 needs about .* GiB but 1.0 GiB"):
        generate(LeatherParams().replace({"maps.size": 65536}))
    p = LeatherParams().replace({"mesh.side": 8})
    mesh = build_mesh(8, rng=0)
    with pytest.raises(TypeError, match="params is a LeatherParams: allowed the growth section, GrowthParams"):
        GrowthSolver(mesh, p)
    with pytest.raises(ValueError, match=rf"growth_axis has shape \(3, 2\): allowed \({mesh.triangle_count}, 2\)"):
        GrowthSolver(mesh, p.growth, growth_axis=np.zeros((3, 2)))
    with GrowthSolver(mesh, p.growth) as solver:
        for n in (0, -5, 1.5, "10", True):
            with pytest.raises(ValueError, match=r"n = .* is not allowed: a whole number of steps >= 1"):
                solver.step(n)
        solver.step(3)
        assert solver.steps == 3
    assert LeatherParams().replace({"seed": 7.0}).seed == 7


@pytest.mark.parametrize("overrides, expect", [
    ({"crista.alpha": 10**400}, "crista.alpha = an integer of 401 digits is out of range: allowed 0.5 <= alpha <= 3.0"),
    ({"seed": 10**5000}, "seed = an integer of 5001 digits is out of range"),
    ({"mesh.side": [10**5000, 3]}, "mesh.side = [an integer of 5001 digits, 3] is out of range"),
    ({"mesh.side": "9" * 5000}, "is out of range"),
    ({"maps.normal_convention": 10**5000}, "maps.normal_convention = an integer of 5001 digits is not allowed"),
    ({"maps.material": 10**5000}, "is not a boolean"),
    ({"maps.size": "٣٢"}, "is not of the form N or WxH"),  # other scripts' digits: int() reads them, we do not
])
def test_numbers_beyond_any_float_or_python_s_digit_limit_are_one_short_line(overrides, expect):
    """A float field given an integer beyond any float was an OverflowError traceback; more than
    4300 digits anywhere a ValueError (Python's limit for int ↔ str)."""
    with pytest.raises(ParamError) as info:
        load_preset("default").replace(overrides)
    assert expect in str(info.value) and len(str(info.value)) < 240, str(info.value)


def test_huge_integers_in_toml_text_are_one_line(tmp_path):
    config = tmp_path / "p.toml"
    config.write_text(f"seed = {'9' * 5000}\n")
    with pytest.raises(ParamError, match="holds a number that cannot be read"):
        load_config(config)
    with pytest.raises(ParamError, match=r"^seed = a number of 5000 characters is out of range: allowed an integer"):
        parse_assignment("seed=" + "9" * 5000)


def test_numpy_scalars_and_arrays_are_the_values_they_hold():
    np = pytest.importorskip("numpy")
    p = load_preset("default").replace({"dent.count": np.int64(5), "crista.alpha": np.float32(1.5),
                                        "maps.material": np.bool_(False), "maps.size": np.array([64, 64]),
                                        "seed": np.uint32(7)})
    assert (p.dent.count, p.crista.alpha, p.maps.material, p.maps.size, p.seed) == (5, 1.5, False, (64, 64), 7)
    assert type(p.dent.count) is int and type(p.maps.material) is bool and type(p.crista.alpha) is float


def test_minus_zero_is_zero_in_the_parameters_and_their_file(tmp_path):
    p = load_preset("default").replace({"dent.depth": -0.0})
    assert str(p.dent.depth) == "0.0" and "-0.0" not in p.to_toml()
    assert p.to_toml() == load_preset("default").replace({"dent.depth": 0.0}).to_toml()


def test_a_config_file_with_a_byte_order_mark_is_read(tmp_path):
    config = tmp_path / "bom.toml"
    config.write_bytes("\ufeffseed = 3\n".encode("utf-8"))
    assert load_config(config).seed == 3

# Cycles 5.0 behaviour our engine must reproduce, measured by small scripted renders (cycles_facts).
"""If a Blender upgrade changes one of these, this file fails first and docs/testing.md
"Cycles facts measured" must be revisited together with the engine."""

import math

import pytest

from tests.harness import cycles_facts as cf
from tests.scenes import analytic as an


@pytest.fixture(scope="module")
def vis():
    return cf.fact_light_visibility()


def test_lights_are_invisible_to_camera_by_default(vis):
    for k in ("point_r0", "point_r0.3_soft", "point_r0.3_sphere", "spot_r0.3", "area_front",
              "area_back", "sun_angle10"):
        assert vis[k]["lit_pixels"] == 0, k
        assert vis[k]["default_visible_camera"] is False, k
    assert vis["operator_light_visible_camera"] is False


def test_visible_lights_show_their_radiance(vis):
    lp = an.sphere_radiance(100.0, 0.3)
    for k in ("on:point_r0.3_soft", "on:point_r0.3_sphere", "on:spot_r0.3"):
        assert vis[k]["center"] == pytest.approx(lp, rel=1e-5), k
    assert vis["on:area_front"]["center"] == pytest.approx(an.area_radiance(100.0, 0.36), rel=1e-5)
    assert vis["on:area_back"]["lit_pixels"] == 0            # area lights are one-sided
    sun = 1.0 / (math.pi * math.sin(math.radians(5.0)) ** 2)  # S / (pi sin^2(angle/2))
    assert vis["on:sun_angle10"]["center"] == pytest.approx(sun, rel=1e-4)


def test_point_radius_ignores_object_scale():
    r = cf.fact_point_radius_scale()
    assert r["r0.2_s2"]["lit_pixels"] == r["r0.2_s1"]["lit_pixels"]
    assert r["r0.2_s2"]["center"] == pytest.approx(r["r0.2_s1"]["center"], rel=1e-6)
    assert r["r0.4_s1"]["lit_pixels"] > 2.5 * r["r0.2_s1"]["lit_pixels"]


def test_area_size_follows_object_scale():
    r = cf.fact_area_scale()
    for k in ("s1", "s2x", "s2x_3z"):
        assert r[k]["center"] == pytest.approx(r[k]["expected"], rel=1e-5), k  # P/(pi A_scaled)
    assert r["s2x"]["lit_pixels"] > 1.7 * r["s1"]["lit_pixels"]
    assert r["s2x_3z"]["center"] == pytest.approx(r["s2x"]["center"], rel=1e-6)  # z ignored


def test_spot_cone_follows_nonuniform_scale():
    r = cf.fact_spot_scale()
    px = 6.0 / 64
    half = r["expected_half_width"]                     # 2 m * tan(30 deg)
    assert abs(r["unscaled"]["half_width_x"] - half) < 1.5 * px
    assert abs(r["scale_2_1_1"]["half_width_x"] - 2 * half) < 1.5 * px   # x stretched
    assert abs(r["scale_2_1_1"]["half_width_y"] - half) < 1.5 * px       # y unchanged
    assert abs(r["scale_1_1_3"]["half_width_x"] - half / 3) < 1.5 * px   # z scale narrows
    # on-axis intensity is not renormalised by the scale
    assert r["scale_2_1_1"]["center"] == pytest.approx(r["unscaled"]["center"], rel=1e-6)


def test_area_one_sided_emission_mesh_two_sided():
    r = cf.fact_sidedness()
    assert r["area_facing_floor"]["floor"] == pytest.approx(r["expected_floor_area"], rel=5e-3)
    assert r["area_facing_away"]["floor"] == 0.0
    assert r["area_facing_away"]["view"] == 0.0
    for k in ("mesh_normal_to_floor", "mesh_normal_away"):
        assert r[k]["floor"] == pytest.approx(r["expected_floor_mesh"], rel=5e-3), k
        assert r[k]["view"] == pytest.approx(10.0, rel=1e-6), k  # seen from its back too


def test_depth_pass_is_view_axis_z():
    r = cf.fact_depth()
    assert r["center"] == pytest.approx(5.0, rel=1e-5)
    assert r["corner"] == pytest.approx(5.0, rel=1e-5)
    assert r["depth_is"] == "view-axis z"
    assert r["background_depth"] == pytest.approx(1e10, rel=1e-6)  # no hit


def test_pixel_filter_defaults_and_widths():
    r = cf.fact_pixel_filter()
    assert (r["default_type"], r["default_width"]) == ("BLACKMAN_HARRIS", 1.5)
    for k in ("BLACKMAN_HARRIS_1.5", "BOX_1.0", "GAUSSIAN_1.5", "BLACKMAN_HARRIS_3.0"):
        assert r[k]["max_abs_err"] < 0.02, (k, r[k])


def test_film_transparent_alpha():
    r = cf.fact_film_transparent()
    o, t = r["opaque"], r["transparent"]
    assert o["bg_alpha"] == 1.0 and o["bg_rgb"] == [0.5, 0.5, 0.5] and o["n_fractional_alpha"] == 0
    assert t["bg_alpha"] == 0.0 and t["bg_rgb"] == [0.0, 0.0, 0.0]
    assert t["obj_alpha"] == 1.0 and t["n_fractional_alpha"] > 0   # filtered edges
    assert t["obj_rgb"] == pytest.approx(o["obj_rgb"], rel=1e-3)  # world still lights it


def test_principled_multiscatter_default_and_ggx_energy_loss():
    r = cf.fact_principled_distribution()
    assert r["default_distribution"] == "MULTI_GGX"
    for rough in (0.2, 0.6, 1.0):
        m = r[f"metal_white_r{rough}"]
        assert m["MULTI_GGX"]["disc_mean"] == pytest.approx(1.0, abs=0.01)  # energy conserving
    assert r["metal_white_r0.6"]["GGX"]["disc_mean"] < 0.85
    assert r["metal_white_r1.0"]["GGX"]["disc_mean"] < 0.4
    assert r["dielectric_white_r1.0"]["GGX"]["disc_mean"] < 0.98
    assert r["dielectric_white_r1.0"]["MULTI_GGX"]["disc_mean"] == pytest.approx(1.0, abs=0.01)

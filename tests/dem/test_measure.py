"""Pile-angle measurement: synthetic cones of spheres, synthetic photos, slopes, bad input."""
import numpy as np
import pytest
from PIL import Image

from dem.labtests import measure_pile_angle, measure_pile_angle_image, save_angle_figure
from dem.labtests.measure import otsu_threshold


def cone_of_spheres(alpha_deg, *, base_radius=0.03, r=0.0006, n_surface=4000, n_inside=2000,
                    centre=(0.01, -0.02), seed=0):
    """Spheres tangent to (just below) a cone surface of angle alpha, plus spheres inside it."""
    rng = np.random.default_rng(seed)
    t = np.tan(np.radians(alpha_deg))
    height = base_radius * t
    depth = r / np.cos(np.radians(alpha_deg))  # a sphere of radius r touching the surface
    rho = base_radius * np.sqrt(rng.random(n_surface))  # uniform by area
    phi = rng.random(n_surface) * 2 * np.pi
    surf = np.c_[rho * np.cos(phi), rho * np.sin(phi), height - rho * t - depth]
    rho = base_radius * np.sqrt(rng.random(n_inside))
    phi = rng.random(n_inside) * 2 * np.pi
    z = rng.random(n_inside) * (height - rho * t - depth)
    inside = np.c_[rho * np.cos(phi), rho * np.sin(phi), z]
    return np.r_[surf, inside] + [centre[0], centre[1], 0.0]


@pytest.mark.parametrize("alpha", [20.0, 30.0, 40.0])
def test_cone_of_spheres_angle_recovered(alpha):
    P = cone_of_spheres(alpha, seed=int(alpha))
    assert len(P) >= 5000
    res = measure_pile_angle(P, 0.0006)
    assert abs(res["angle"] - alpha) < 0.5
    assert res["n"] == 4 and res["sd_of"] == "views"
    assert 0.0 <= res["sd"] < 0.5
    # per-view and per-flank results are there and agree
    assert set(res["angles_by_view"]) == {0.0, 45.0, 90.0, 135.0}
    for v in res.views:
        assert set(v.flanks) == {"left", "right"}
        assert v.flanks["left"].slope > 0 > v.flanks["right"].slope
        for f in v.flanks.values():
            assert abs(f.angle - alpha) < 1.0 and f.n_points > 20


def test_cone_fitted_lines_pass_through_the_cone_profile():
    alpha, rb = 30.0, 0.03
    P = cone_of_spheres(alpha, base_radius=rb)
    res = measure_pile_angle(P, 0.0006, azimuths=[90], axis_center=(0.01, -0.02))
    right = res.views[0].flanks["right"]
    # the cone profile is h = rb tan(alpha) - s tan(alpha) for s > 0; within a pixel or two
    s_mid = 0.5 * rb
    assert abs((right.intercept + right.slope * s_mid) - (rb - s_mid) * np.tan(np.radians(alpha))) < 0.0008


def test_radii_array_and_outlier_particle_ignored():
    P = cone_of_spheres(25.0)
    R = np.full(len(P), 0.0006)
    P = np.r_[P, [[0.2, 0.2, 0.05]]]  # a particle in flight, far from the pile
    R = np.r_[R, 0.0006]
    res = measure_pile_angle(P, R, pixel_size=0.0003, azimuths=(0, 90))
    assert abs(res.angle - 25.0) < 0.5


def slope_in_box(beta_deg, *, length=0.15, width=0.05, z_high=0.08, r=0.001, n=6000, seed=3):
    """A seed-box fill whose free surface falls from z_high at x=0 with angle beta."""
    rng = np.random.default_rng(seed)
    t = np.tan(np.radians(beta_deg))
    x = rng.random(n) * length
    y = rng.random(n) * width
    top = z_high - x * t
    keep = top > 2 * r
    x, y, top = x[keep], y[keep], top[keep]
    surf = np.c_[x, y, top - r / np.cos(np.radians(beta_deg))]
    inner = np.c_[x, y, rng.random(x.size) * (top - r)]
    return np.r_[surf, inner]


def test_one_sided_slope():
    beta = 34.7
    P = slope_in_box(beta)
    res = measure_pile_angle(P, 0.001, kind="slope", slope_limits=(0.02, 0.09))
    assert res["kind"] == "slope" and res["n"] == 1 and res["sd_of"] == "fit"
    assert abs(res["angle"] - beta) < 0.5
    f = res.views[0].flanks["slope"]
    assert f.slope < 0 and 0.02 <= f.s_range[0] < f.s_range[1] <= 0.09
    # without limits: whole surface, trimmed at both ends
    res2 = measure_pile_angle(P, 0.001, kind="slope")
    assert abs(res2["angle"] - beta) < 0.5


def pile_photo(alpha_deg, *, dark_pile=True, width=640, height=360, half_base=260, noise=25.0,
               rounded=True, seed=0):
    """A side 'photo' of a cone pile standing on the bottom edge, with grey noise."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:height, 0:width]
    h_from_bottom = height - 0.5 - yy
    cx = width / 2.0 + 7.3
    prof = (half_base - np.abs(xx + 0.5 - cx)) * np.tan(np.radians(alpha_deg))
    if rounded:  # a rounded apex, as real piles have
        prof = np.minimum(prof, prof.max() - 6.0 + 0.0 * prof)
    inside = h_from_bottom < prof
    fg, bg = (60.0, 200.0) if dark_pile else (210.0, 40.0)
    img = np.where(inside, fg, bg) + rng.normal(0.0, noise, inside.shape)
    salt = rng.random(inside.shape) < 0.01
    img[salt] = rng.choice([0.0, 255.0], size=salt.sum())
    img = np.clip(img, 0, 255).astype(np.uint8)
    return np.repeat(img[:, :, None], 3, axis=2)


@pytest.mark.parametrize("alpha", [20.0, 30.0, 40.0])
@pytest.mark.parametrize("dark", [True, False])
def test_photo_angle_recovered(tmp_path, alpha, dark):
    arr = pile_photo(alpha, dark_pile=dark, seed=int(alpha) + dark)
    path = tmp_path / f"pile_{alpha:g}_{dark}.png"
    Image.fromarray(arr).save(path)
    res = measure_pile_angle_image(path)  # polarity decided automatically
    assert abs(res["angle"] - alpha) < 0.5
    assert res["sd_of"] == "flanks" and len(res["flank_angles"]) == 2
    # giving the polarity explicitly gives the same answer
    res2 = measure_pile_angle_image(path, dark_pile=dark)
    assert res2["angle"] == pytest.approx(res["angle"])


def test_photo_jpeg_with_floor_plate(tmp_path):
    arr = pile_photo(28.0, height=300)
    plate = np.full((40, arr.shape[1], 3), 50, np.uint8)  # a dark plate under the pile, same class
    arr = np.concatenate([arr, plate], axis=0)
    path = tmp_path / "pile.jpg"
    Image.fromarray(arr).save(path, quality=90)
    res = measure_pile_angle_image(path)
    assert abs(res.angle - 28.0) < 0.5
    res_floor = measure_pile_angle_image(path, floor_row=300)
    assert abs(res_floor.angle - 28.0) < 0.5


def test_photo_slope_and_pixel_size(tmp_path):
    h, w, beta = 300, 500, 34.7
    yy, xx = np.mgrid[0:h, 0:w]
    surface = 260 - (xx + 0.5) * np.tan(np.radians(beta))
    img = np.where(h - 0.5 - yy < surface, 70, 190).astype(float)
    img += np.random.default_rng(1).normal(0, 15, img.shape)
    res = measure_pile_angle_image(np.clip(img, 0, 255), kind="slope", pixel_size=1e-4,
                                   slope_limits=(0.005, 0.03))
    assert abs(res.angle - beta) < 0.5 and res.unit == "m"


def test_otsu_threshold_separates_two_levels():
    v = np.r_[np.full(100, 50.0), np.full(300, 180.0)]
    t = otsu_threshold(v)
    assert 50.0 <= t < 180.0


def test_figure_written(tmp_path):
    res = measure_pile_angle(cone_of_spheres(30.0), 0.0006, azimuths=(0, 90))
    out = save_angle_figure(res, tmp_path / "fit.png")
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size[0] > 300
    res_img = measure_pile_angle_image(pile_photo(30.0), image_path=tmp_path / "photo_fit.png")
    assert (tmp_path / "photo_fit.png").stat().st_size > 1000 and res_img.n == 1


def test_bad_sphere_input():
    with pytest.raises(ValueError, match="empty"):
        measure_pile_angle(np.zeros((0, 3)), 0.001)
    P = cone_of_spheres(30.0, n_surface=200, n_inside=0)
    R = np.full(len(P), 0.0006)
    R[7] = -0.001
    with pytest.raises(ValueError, match="sphere 7"):
        measure_pile_angle(P, R)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        measure_pile_angle(np.zeros((5, 2)), 0.001)
    with pytest.raises(ValueError, match="kind"):
        measure_pile_angle(P, 0.0006, kind="heap")
    with pytest.raises(ValueError, match="apex_exclude"):
        measure_pile_angle(P, 0.0006, apex_exclude=0.6, toe_exclude=0.5)


def test_image_without_pile_names_the_file(tmp_path):
    blank = tmp_path / "blank.png"
    Image.fromarray(np.full((200, 300), 180, np.uint8)).save(blank)
    with pytest.raises(ValueError, match="blank.png: no pile found"):
        measure_pile_angle_image(blank)
    noise = tmp_path / "noise.png"
    rng = np.random.default_rng(0)
    Image.fromarray(rng.integers(0, 256, (200, 300), dtype=np.uint8)).save(noise)
    with pytest.raises(ValueError, match="noise.png: no pile found"):
        measure_pile_angle_image(noise)
    with pytest.raises(ValueError, match="missing.png: file not found"):
        measure_pile_angle_image(tmp_path / "missing.png")
    text = tmp_path / "notes.png"
    text.write_text("not an image")
    with pytest.raises(ValueError, match="notes.png"):
        measure_pile_angle_image(text)


def fill_with_plateau(beta_deg, *, length=0.15, width=0.05, fill=0.06, r=0.001, n=9000, seed=5):
    """A seed box after discharge: a flat top at `fill`, then a slope of angle beta down to
    the outlet at x = length (surface h(x) = min(fill, (length - x) tan beta))."""
    rng = np.random.default_rng(seed)
    t = np.tan(np.radians(beta_deg))
    x = rng.random(n) * length
    y = rng.random(n) * width
    top = np.minimum(fill, (length - x) * t)
    keep = top > 2 * r
    x, y, top = x[keep], y[keep], top[keep]
    on_slope = (length - x) * t < fill
    depth = np.where(on_slope, r / np.cos(np.radians(beta_deg)), r)
    surf = np.c_[x, y, top - depth]
    inner = np.c_[x, y, rng.random(x.size) * (top - r)]
    return np.r_[surf, inner]


@pytest.mark.parametrize("beta", [20.0, 30.0, 40.0])
def test_slope_with_flat_top_fitted_from_crest_to_toe(beta):
    fill = 0.04 if beta < 25 else 0.06
    P = fill_with_plateau(beta, fill=fill)
    res = measure_pile_angle(P, 0.001, kind="slope", pixel_size=0.00025)
    assert abs(res["angle"] - beta) < 0.5
    f = res.views[0].flanks["slope"]
    crest = 0.15 - fill / np.tan(np.radians(beta))
    # the window starts past the crest and ends before the toe
    assert crest < f.s_range[0] and f.s_range[1] < 0.15
    # the old rule (the whole boundary trimmed by fractions of its width) takes in the flat
    # top and gives a lower angle: the crest-to-toe window is what makes the difference
    s = res.views[0].boundary_s
    h = res.views[0].boundary_h
    ok = np.isfinite(h)
    lo, hi = s[ok].min(), s[ok].max()
    naive = (s >= lo + 0.15 * (hi - lo)) & (s <= hi - 0.15 * (hi - lo)) & ok
    m = np.polyfit(s[naive], h[naive], 1)[0]
    assert np.degrees(np.arctan(-m)) < beta - 1.0


@pytest.mark.parametrize("beta", [20.0, 30.0, 40.0])
def test_photo_of_box_slope_with_flat_top(beta):
    h, w = 320, 600
    fill = 140 if beta < 25 else 220
    yy, xx = np.mgrid[0:h, 0:w]
    surface = np.minimum(fill, (w - 0.5 - xx) * np.tan(np.radians(beta)))
    img = np.where(h - 0.5 - yy < surface, 60, 200).astype(float)
    img += np.random.default_rng(int(beta)).normal(0, 20, img.shape)
    res = measure_pile_angle_image(np.clip(img, 0, 255).astype(np.uint8), kind="slope")
    assert abs(res.angle - beta) < 0.5


def test_figure_as_png_bytes():
    from dem.labtests import angle_figure_png

    res = measure_pile_angle(cone_of_spheres(30.0, n_surface=1500, n_inside=500), 0.0006,
                             azimuths=(0, 90))
    png = angle_figure_png(res)
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    import io
    with Image.open(io.BytesIO(png)) as im:
        assert im.size[0] > 300

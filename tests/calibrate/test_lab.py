"""`calibrate lab`: formulas against hand-computed values, fits, bad input, the command."""
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from calibrate import lab
from calibrate.cli import main
from calibrate.errors import UserError
from calibrate.lab.modulus import _contact_eccentricity_sq
from dem.shapes import seed_volume

EXAMPLE = Path(__file__).resolve().parents[2] / "studies" / "lab_example"


def write(path, text):
    path.write_text(text)
    return path


# ---- restitution, friction, density -------------------------------------------------

def test_restitution_known_heights():
    e = lab.restitution_from_heights([150.0, 150.0, 100.0], [31.74, 150.0, 25.0])
    np.testing.assert_allclose(e, [math.sqrt(31.74 / 150), 1.0, 0.5])
    assert e[0] == pytest.approx(0.46, abs=1e-4)  # Study A: 0.46 from a 150 mm drop


def test_restitution_rebound_above_drop_names_the_line(tmp_path):
    f = write(tmp_path / "drop.csv", "# a comment line\npair,drop_height_mm,rebound_height_mm\n"
                                    "s-steel,150,30\ns-steel,150,151\n")
    t = lab.read_table(f, ["drop_height_mm", "rebound_height_mm"], optional=["pair"])
    with pytest.raises(UserError, match=r"drop.csv, line 4, column 'rebound_height_mm'.*above the drop"):
        lab.restitution_from_heights(t.columns["drop_height_mm"], t.columns["rebound_height_mm"], where=t.where)


def test_summary_ci_is_student_t():
    est = lab.summarize([0.44, 0.46, 0.48])
    assert est.mean == pytest.approx(0.46) and est.sd == pytest.approx(0.02)
    half = 4.302652729911275 * 0.02 / math.sqrt(3)  # t(0.975, 2)
    assert est.ci95 == pytest.approx((0.46 - half, 0.46 + half))


def test_friction_is_tan_of_angle():
    mu = lab.friction_from_angles([45.0, 27.0, 11.86])
    np.testing.assert_allclose(mu, [1.0, 0.50953, 0.21], atol=1e-4)


@pytest.mark.parametrize("angle", [0.0, 90.0, -5.0, 120.0])
def test_friction_angle_outside_range(angle):
    with pytest.raises(UserError, match=r"row 2, column 'angle_deg'.*outside \(0, 90\)"):
        lab.friction_from_angles([30.0, angle])


def test_density_and_compensation():
    rho = lab.density_from_displacement([10.0], [10.0 / 0.954])
    assert rho[0] == pytest.approx(954.0)
    # Study A: 954 kg/m^3 real seed, 1063 kg/m^3 for the sphere-filled model
    assert lab.compensated_density(954.0, 1 - 954.0 / 1063.0) == pytest.approx(1063.0)
    assert lab.compensated_density(954.0, 0.1025) == pytest.approx(1062.95, abs=0.01)
    with pytest.raises(UserError, match="mass_g"):
        lab.density_from_displacement([10.0, -1.0], [10.0, 1.0])


# ---- axes -----------------------------------------------------------------------------

def test_axes_reduction_study_a_means(tmp_path):
    rows = "\n".join(f"{L},{W},{T}" for L, W, T in [(9.32, 5.00, 4.57)] * 2 + [(9.0, 5.2, 4.4), (9.64, 4.8, 4.74)])
    t = lab.read_table(write(tmp_path / "axes.csv", "length_mm,width_mm,thickness_mm\n" + rows + "\n"),
                       ["length_mm", "width_mm", "thickness_mm"])
    r = lab.reduce_axes(t)
    # four seeds whose mean axes are Study A's: 9.32, 5.00, 4.57 mm -> 74.98 mm^3 (near 75)
    assert (r.length.mean, r.width.mean, r.thickness.mean) == pytest.approx((9.32, 5.00, 4.57))
    assert r.length.n == 4
    assert r.volume_of_mean_axes == pytest.approx(74.982, abs=1e-3)
    # the mean of the volumes differs (here W and T vary in opposite senses, so it is lower)
    assert r.volume.mean == pytest.approx(74.920, abs=1e-3)
    assert r.volume.mean == pytest.approx(np.mean(seed_volume(*np.array(
        [(9.32, 5.00, 4.57)] * 2 + [(9.0, 5.2, 4.4), (9.64, 4.8, 4.74)]).T)))
    assert r.sphericity.mean == pytest.approx(np.mean(np.cbrt([9.32 * 5 * 4.57] * 2 + [9 * 5.2 * 4.4, 9.64 * 4.8 * 4.74])
                                                      / np.array([9.32, 9.32, 9.0, 9.64])))
    assert r.aspect_w_l.mean == pytest.approx(np.mean([5 / 9.32, 5 / 9.32, 5.2 / 9.0, 4.8 / 9.64]))
    assert 0 < r.shapiro_p <= 1


@pytest.mark.parametrize("row, match", [
    ("9.0,9.5,4.0", r"line 3, column 'width_mm'.*larger than the length"),
    ("-9.0,5.0,4.0", r"line 3, column 'length_mm'.*must be > 0"),
    ("9.0,5.0,abc", r"line 3, column 'thickness_mm'.*not a number"),
])
def test_axes_bad_rows(tmp_path, row, match):
    f = write(tmp_path / "axes.csv", f"length_mm,width_mm,thickness_mm\n9.3,5.0,4.6\n{row}\n9.1,4.9,4.5\n")
    with pytest.raises(UserError, match=match):
        lab.reduce_axes(lab.read_table(f, ["length_mm", "width_mm", "thickness_mm"]))


def test_missing_column_lists_header(tmp_path):
    f = write(tmp_path / "axes.csv", "L,W,T\n9,5,4\n")
    with pytest.raises(UserError, match=r"axes.csv: missing column\(s\) \['length_mm'"):
        lab.read_table(f, ["length_mm", "width_mm", "thickness_mm"])


# ---- ellipse fit and curvature radii -------------------------------------------------

@pytest.mark.parametrize("angle", [0.0, 0.4, 2.2])
def test_ellipse_fit_recovers_axes_and_radii(angle):
    rng = np.random.default_rng(7)
    a, b = 4.66, 2.285
    t = rng.random(400) * 2 * np.pi
    c, s = np.cos(angle), np.sin(angle)
    x = 3.0 + c * a * np.cos(t) - s * b * np.sin(t) + rng.normal(0, 0.02, t.size)
    y = -1.0 + s * a * np.cos(t) + c * b * np.sin(t) + rng.normal(0, 0.02, t.size)
    e = lab.fit_ellipse(x, y)
    assert e.a == pytest.approx(a, rel=0.01) and e.b == pytest.approx(b, rel=0.01)
    assert e.r_minor_vertex == pytest.approx(a * a / b, rel=0.01)
    assert e.r_major_vertex == pytest.approx(b * b / a, rel=0.01)
    assert e.center == pytest.approx((3.0, -1.0), abs=0.01)
    assert e.rms_residual == pytest.approx(0.02, rel=0.3)


def test_ellipse_from_photo(tmp_path):
    px, a, b = 0.01, 2.5, 2.285
    h, w = 560, 620
    yy, xx = np.mgrid[0:h, 0:w]
    inside = ((xx + 0.5 - 300) / (a / px)) ** 2 + ((yy + 0.5 - 270) / (b / px)) ** 2 <= 1
    img = np.where(inside, 210.0, 40.0) + np.random.default_rng(0).normal(0, 15, inside.shape)
    f = tmp_path / "section.png"
    Image.fromarray(np.clip(img, 0, 255).astype(np.uint8)).save(f)  # light seed on dark ground
    x, y = lab.contour_from_image(f, px)
    e = lab.fit_ellipse(x, y)
    assert e.a == pytest.approx(a, rel=0.005) and e.b == pytest.approx(b, rel=0.005)
    assert e.r_minor_vertex == pytest.approx(a * a / b, rel=0.01)


def test_contour_photo_without_seed(tmp_path):
    f = tmp_path / "empty.png"
    Image.fromarray(np.full((100, 100), 128, np.uint8)).save(f)
    with pytest.raises(UserError, match="empty.png"):
        lab.contour_from_image(f, 0.01)


# ---- Hertz / ASAE S368.4 ---------------------------------------------------------------

def test_asae_formula_is_hertz_for_a_sphere():
    """A sphere between plates: D = 2 (9 F^2 / (16 R E*^2))^(1/3) (Hertz, rigid plates)."""
    R, E, nu, F = 4e-3, 20e6, 0.3, 12.0
    Es = E / (1 - nu**2)
    D = 2 * (9 * F**2 / (16 * R * Es**2)) ** (1 / 3)
    assert lab.elastic_modulus_asae(F, D, nu, (R, R)) == pytest.approx(E, rel=1e-10)
    # the sphere value of K in closed form, with the printed constant 0.338: 1.3503
    # (the 1.3514 recalled from the standard's table goes with 0.3376; not verified here)
    assert lab.asae_K(0.0) == pytest.approx((9 / 32) ** (1 / 3) / 0.338 ** (2 / 3), rel=1e-12)


def test_asae_K_decreases_and_contact_shape_follows_hertz():
    cs = [0.0, 0.2, 0.4, 0.6, 0.8, 0.95]
    K = [lab.asae_K(c) for c in cs]
    assert all(k1 > k2 for k1, k2 in zip(K, K[1:]))
    # the contact ellipse's axis ratio b/a is close to (A/B)^(2/3) (Johnson, eq. 4.37 approx.)
    for c in (0.2, 0.5, 0.8):
        m = _contact_eccentricity_sq(c)
        ratio = (1 - c) / (1 + c)  # A/B
        assert math.sqrt(1 - m) == pytest.approx(ratio ** (2 / 3), rel=0.03)


def test_compression_round_trip_and_printed_form(tmp_path):
    R = (9.5e-3, 2.73e-3)
    E, nu = 35e6, 0.19
    C = E / lab.elastic_modulus_asae(1.0, 1.0, nu, R)
    d = np.arange(0.0, 0.62, 0.02)
    rows = "\n".join(f"1,{di:.3f},{C * (di * 1e-3) ** 1.5:.6f}" for di in d)
    f = write(tmp_path / "c.csv", "seed,deformation_mm,force_N\n" + rows + "\n")
    res = lab.compression_modulus(lab.read_table(f, ["deformation_mm", "force_N"], optional=["seed"]),
                                  nu, R, fit_range_mm=(0.05, 0.6))
    assert res.E_pa[0] == pytest.approx(E, rel=1e-4)
    # the printed form, with the exponents dropped, at D = 0.6 mm (SI units)
    F06 = C * (0.6e-3) ** 1.5
    K = lab.asae_K(lab.hertz_contact_cos_theta(*R))
    printed = 0.338 * K * F06 * (1 - nu**2) / 0.6e-3 * 2 * (1 / R[0] + 1 / R[1])
    assert res.E_printed_pa[0] == pytest.approx(printed, rel=1e-4)
    assert abs(res.E_printed_pa[0] / E - 1) > 0.2
    assert lab.shear_modulus(E, nu) == pytest.approx(E / 2.38)


# ---- the command -------------------------------------------------------------------------

def copy_example(tmp_path):
    dst = tmp_path / "ex"
    shutil.copytree(EXAMPLE, dst, ignore=shutil.ignore_patterns("*_derived.yaml", "*_plots", "__pycache__"))
    return dst


def test_command_on_the_example(tmp_path, capsys):
    ex = copy_example(tmp_path)
    out = tmp_path / "derived.yaml"
    assert main(["lab", str(ex / "raw.yaml"), "-o", str(out), "--plots", str(tmp_path / "plots")]) == 0
    printed = capsys.readouterr().out
    assert "elastic modulus E (ASAE S368.4)" in printed and "target stacking_angle" in printed
    doc = yaml.safe_load(out.read_text())
    m, t = doc["material"], doc["targets"]
    assert set(m["length_mm"]) == {"mean", "sd", "n"} and m["length_mm"]["n"] == 100
    # positively correlated axes (a common size factor in the example): mean of volumes is larger
    assert m["volume_mm3"]["mean"] > m["volume_mm3"]["volume_of_mean_axes"]
    # the synthetic compression records were made with E = 35 MPa (seed sd 3 MPa)
    assert 30 < m["elastic_modulus_mpa"]["mean"] < 40
    assert m["shear_modulus_mpa"]["mean"] == pytest.approx(m["elastic_modulus_mpa"]["mean"] / 2.38, rel=1e-3)
    assert m["restitution"]["seed-steel"]["n"] == 10
    assert set(m["sliding_friction"]["seed-steel"]) == {"mean", "sd", "n", "ci95"}
    assert abs(t["stacking_angle_deg"]["mean"] - 24.9) < 1.0 and t["stacking_angle_deg"]["n"] == 5
    # contour radii: the example seed sections have a^2/b = 9.505 mm and 2.735 mm
    assert m["contact_radii_mm"]["upper"] == pytest.approx([4.66**2 / 2.285, 2.5**2 / 2.285], rel=0.01)
    plots = sorted(p.name for p in (tmp_path / "plots").iterdir())
    assert "volume_histogram.png" in plots and sum(p.startswith("angle_") for p in plots) == 5


def test_command_bad_rebound_exits_2(tmp_path, capsys):
    ex = copy_example(tmp_path)
    lines = (ex / "drop.csv").read_text().splitlines()
    parts = lines[4].split(",")
    parts[3] = "160.0"  # rebound above the 150 mm drop
    lines[4] = ",".join(parts)
    (ex / "drop.csv").write_text("\n".join(lines) + "\n")
    assert main(["lab", str(ex / "raw.yaml"), "--no-plots", "-o", str(tmp_path / "o.yaml")]) == 2
    err = capsys.readouterr().err
    assert "drop.csv, line 5, column 'rebound_height_mm'" in err and "above the drop height" in err


def test_command_photo_without_pile(tmp_path, capsys):
    ex = copy_example(tmp_path)
    Image.fromarray(np.full((200, 300, 3), 200, np.uint8)).save(ex / "pile_3.png")
    assert main(["lab", str(ex / "raw.yaml"), "--no-plots", "-o", str(tmp_path / "o.yaml")]) == 2
    err = capsys.readouterr().err
    assert "pile_3.png: no pile found" in err


def test_unknown_key_is_rejected(tmp_path):
    f = write(tmp_path / "raw.yaml", "axes: axes.csv\nfrction: tilt.csv\n")
    with pytest.raises(UserError, match=r"unknown key\(s\) \['frction'\]"):
        lab.run_lab(f)

"""``run_lab``: the raw-data file reduced section by section (the logic of ``calibrate lab``).

Each section of the file (format: :mod:`calibrate.lab`) has a function here that checks its
keys, reads its data, adds its rows to the printed table and its entries to ``material:``
or ``targets:``, and draws its plots; :mod:`calibrate.commands.lab` prints and writes the
:class:`LabResult`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from calibrate.errors import UserError
from calibrate.lab.coefficients import friction_from_angles, restitution_from_heights
from calibrate.lab.contours import contour_from_image, fit_ellipse
from calibrate.lab.estimates import _round, summarize
from calibrate.lab.modulus import asae_K, compression_modulus, hertz_contact_cos_theta, shear_modulus
from calibrate.lab.plots import _ellipse_plot, _volume_histogram
from calibrate.lab.printout import _row
from calibrate.lab.reading import (
    _COMPRESSION_KEYS,
    _DENSITY_KEYS,
    _PILE_KEYS,
    _check_keys,
    _file_of,
    _load_raw,
    _number,
    read_table,
)
from calibrate.lab.seed import compensated_density, density_from_displacement, reduce_axes
from dem.labtests.measure import measure_pile_angle_image, save_angle_figure


@dataclass
class LabResult:
    """Everything :func:`run_lab` derived: table rows, the YAML sections, the plots written."""

    rows: list
    material: dict
    targets: dict
    plots: list
    notes: list


def run_lab(raw_path, *, plots_dir=None):
    """Reduce the raw data named in ``raw_path`` (see :mod:`calibrate.lab`).

    Returns a :class:`LabResult`; plots go to ``plots_dir`` (skipped when None).
    """
    raw_path = Path(raw_path)
    cfg = _load_raw(raw_path)
    out = LabResult([], {"name": str(cfg.get("name", raw_path.stem))}, {}, [], [])
    if plots_dir is not None:
        plots_dir = Path(plots_dir)
        plots_dir.mkdir(parents=True, exist_ok=True)
    poisson = None
    if "poisson_ratio" in cfg:
        poisson = _number(cfg["poisson_ratio"], f"file {raw_path}, key poisson_ratio", 0.0, 0.5)
        out.material["poisson_ratio"] = {"value": poisson}
        _row(out.rows, "Poisson's ratio (typed)", poisson, "")
    axes = None
    if "axes" in cfg:
        axes = _add_axes(cfg["axes"], raw_path, out, plots_dir)
    if "density" in cfg:
        _add_density(cfg["density"], raw_path, axes, out)
    if "restitution" in cfg:
        _add_restitution(cfg["restitution"], raw_path, out)
    if "friction" in cfg:
        _add_friction(cfg["friction"], raw_path, out)
    if "compression" in cfg:
        _add_compression(cfg["compression"], raw_path, poisson, out, plots_dir)
    if "piles" in cfg:
        _add_piles(cfg["piles"], raw_path, out, plots_dir)
    return out


def _add_axes(entry, raw_path, out, plots_dir):
    """Section ``axes``: sizes, volumes and shape of the seeds; returns the :class:`AxesResult`."""
    rows, material = out.rows, out.material
    t = read_table(raw_path.parent / _file_of(entry, f"file {raw_path}, key axes"),
                   ["length_mm", "width_mm", "thickness_mm"])
    axes = reduce_axes(t)
    out.notes += [f"{t.path.name}: {n}" for n in axes.notes]
    for key, label, est in (("length_mm", "length L", axes.length), ("width_mm", "width W", axes.width),
                            ("thickness_mm", "thickness T", axes.thickness)):
        material[key] = est.to_yaml(ci=False)
        _row(rows, label, est, "mm")
    material["volume_mm3"] = dict(axes.volume.to_yaml(ci=False), distribution="normal",
                                  shapiro_w=_round(axes.shapiro_w), shapiro_p=_round(axes.shapiro_p),
                                  volume_of_mean_axes=_round(axes.volume_of_mean_axes))
    _row(rows, "volume (mean of seed volumes)", axes.volume, "mm^3",
         f"normal fit; Shapiro-Wilk W {axes.shapiro_w:.4f}, p {axes.shapiro_p:.3f}")
    _row(rows, "volume of the mean axes", axes.volume_of_mean_axes, "mm^3",
         f"{axes.volume.mean - axes.volume_of_mean_axes:+.3f} vs mean of volumes")
    for key, label, est, unit in (
            ("equivalent_diameter_mm", "equivalent sphere diameter", axes.equivalent_diameter, "mm"),
            ("geometric_mean_diameter_mm", "geometric mean diameter", axes.geometric_mean_diameter, "mm"),
            ("sphericity", "sphericity (LWT)^(1/3)/L", axes.sphericity, ""),
            ("aspect_ratio_w_l", "aspect ratio W/L", axes.aspect_w_l, ""),
            ("aspect_ratio_t_l", "aspect ratio T/L", axes.aspect_t_l, "")):
        material[key] = est.to_yaml(ci=False)
        _row(rows, label, est, unit)
    if plots_dir is not None:
        out.plots.append(_volume_histogram(axes, plots_dir / "volume_histogram.png"))
    return axes


def _add_density(dcfg, raw_path, axes, out):
    """Section ``density``: displacement density, 1000-seed mass, the model's compensated density.

    ``axes`` (None when the file has no axes) gives the cross-check mass / mean volume.
    """
    rows, material, base = out.rows, out.material, raw_path.parent
    where = f"file {raw_path}, key density"
    _check_keys(dcfg, _DENSITY_KEYS, where)
    rho = None
    if "displacement" in dcfg:
        t = read_table(base / _file_of(dcfg["displacement"], where + ".displacement"),
                       ["mass_g", "displaced_volume_ml"])
        rho = summarize(density_from_displacement(t.columns["mass_g"], t.columns["displaced_volume_ml"],
                                                  where=t.where), "kg/m^3")
        material["density_kg_m3"] = rho.to_yaml()
        _row(rows, "density (water displacement)", rho, "kg/m^3")
    if "thousand_seed_mass_g" in dcfg:
        v = dcfg["thousand_seed_mass_g"]
        if isinstance(v, str):
            t = read_table(base / v, ["mass_g"])
            vals = t.columns["mass_g"]
            for i in np.flatnonzero(vals <= 0):
                raise UserError(f"{t.where(i, 'mass_g')}: {vals[i]:g} must be > 0")
        else:
            vals = [_number(x, where + f".thousand_seed_mass_g[{i}]", 1e-12)
                    for i, x in enumerate(np.atleast_1d(v))]
        tsm = summarize(vals, "g")
        material["thousand_seed_mass_g"] = tsm.to_yaml()
        _row(rows, "1000-seed mass", tsm, "g")
        if axes is not None:
            # cross-check: mass of one seed over the mean volume
            rho_mv = tsm.mean / 1000.0 / axes.volume.mean * 1e6  # g/mm^3 -> kg/m^3
            _row(rows, "density from 1000-seed mass / mean volume", rho_mv, "kg/m^3", "cross-check only")
    if "model_void_fraction" in dcfg:
        phi = _number(dcfg["model_void_fraction"], where + ".model_void_fraction", 0.0, 0.99)
        if rho is None:
            raise UserError(f"{where}.model_void_fraction needs density.displacement")
        rho_m = compensated_density(rho.mean, phi)
        material["model_density_kg_m3"] = {"value": _round(rho_m), "void_fraction": phi}
        _row(rows, "model element density (compensated)", rho_m, "kg/m^3", f"void fraction {phi:g}")


def _add_restitution(entry, raw_path, out):
    """Section ``restitution``: e = sqrt(h/H) per contact pair."""
    t = read_table(raw_path.parent / _file_of(entry, f"file {raw_path}, key restitution"),
                   ["drop_height_mm", "rebound_height_mm"], optional=["pair"])
    e = restitution_from_heights(t.columns["drop_height_mm"], t.columns["rebound_height_mm"], where=t.where)
    pairs = t.columns.get("pair", np.array(["seed-plate"] * e.size, dtype=object))
    out.material["restitution"] = {}
    for p in dict.fromkeys(pairs):
        est = summarize(e[pairs == p])
        out.material["restitution"][str(p)] = est.to_yaml()
        _row(out.rows, f"restitution {p}", est, "", "e = sqrt(h/H)")


def _add_friction(entry, raw_path, out):
    """Section ``friction``: sliding and rolling coefficients tan(theta) per contact pair."""
    t = read_table(raw_path.parent / _file_of(entry, f"file {raw_path}, key friction"),
                   ["angle_deg"], text=["motion"], optional=["pair"])
    motion = np.array([str(m).lower() for m in t.columns["motion"]], dtype=object)
    for i in np.flatnonzero(~np.isin(motion, ["sliding", "rolling"])):
        raise UserError(f"{t.where(i, 'motion')}: {t.columns['motion'][i]!r}; allowed: sliding, rolling")
    mu = friction_from_angles(t.columns["angle_deg"], where=t.where)
    pairs = t.columns.get("pair", np.array(["seed-plate"] * mu.size, dtype=object))
    for kind in ("sliding", "rolling"):
        sel_k = motion == kind
        if not sel_k.any():
            continue
        out.material[f"{kind}_friction"] = {}
        for p in dict.fromkeys(pairs[sel_k]):
            sel = sel_k & (pairs == p)
            est = summarize(mu[sel])
            out.material[f"{kind}_friction"][str(p)] = est.to_yaml()
            ang = summarize(t.columns["angle_deg"][sel])
            _row(out.rows, f"{kind} friction {p}", est, "", f"tan of {ang.mean:.2f} +/- {ang.sd:.2f} deg")


def _add_compression(ccfg, raw_path, poisson, out, plots_dir):
    """Section ``compression``: elastic modulus (ASAE S368.4), its printed form, shear modulus.

    ``poisson`` is the top-level Poisson's ratio (None when not given), which the section's own
    ``poisson_ratio`` overrides.
    """
    rows, material, base = out.rows, out.material, raw_path.parent
    where = f"file {raw_path}, key compression"
    _check_keys(ccfg, _COMPRESSION_KEYS, where)
    mu_c = ccfg.get("poisson_ratio", poisson)
    if mu_c is None:
        raise UserError(f"{where}: needs poisson_ratio (here or at the top level)")
    mu_c = _number(mu_c, where + ".poisson_ratio", 0.0, 0.5)
    upper, lower = _contact_radii(ccfg, base, where, out, plots_dir)
    t = read_table(base / _file_of(ccfg, where), ["deformation_mm", "force_N"], optional=["seed"])
    fr = ccfg.get("fit_range_mm", [0.0, math.inf])
    if not isinstance(fr, list) or len(fr) != 2:
        raise UserError(f"{where}.fit_range_mm: expected [low, high] in mm")
    fr = [_number(v, where + ".fit_range_mm", 0.0) for v in fr]
    at = ccfg.get("at_deformation_mm")
    at = None if at is None else _number(at, where + ".at_deformation_mm", 0.0)
    comp = compression_modulus(t, mu_c, upper, lower, fit_range_mm=fr, at_deformation_mm=at)
    cos_u = hertz_contact_cos_theta(*upper)
    E = summarize(comp.E_pa / 1e6, "MPa")
    Ep = summarize(comp.E_printed_pa / 1e6, "MPa")
    G = summarize(shear_modulus(comp.E_pa, mu_c) / 1e6, "MPa")
    material["elastic_modulus_mpa"] = dict(E.to_yaml(), method="ASAE S368.4 parallel plates, Hertz fit F = C D^1.5")
    material["elastic_modulus_printed_form_mpa"] = dict(
        Ep.to_yaml(ci=False), note=f"exponents dropped as printed in Study A, at D = {comp.at_deformation_m * 1e3:g} mm; "
                                   "for comparison only")
    material["shear_modulus_mpa"] = G.to_yaml()
    material["contact_radii_mm"] = {"upper": [_round(r * 1e3) for r in upper],
                                    "lower": [_round(r * 1e3) for r in lower],
                                    "cos_theta": _round(cos_u), "K": _round(asae_K(cos_u))}
    _row(rows, "contact cos(theta), K", cos_u, "", f"K = {asae_K(cos_u):.4f}")
    _row(rows, "elastic modulus E (ASAE S368.4)", E, "MPa", f"fit rms {100 * comp.rms_rel.max():.1f} % of Fmax")
    _row(rows, "E by the printed form (no exponents)", Ep, "MPa",
         f"at D = {comp.at_deformation_m * 1e3:g} mm; not Hertz, do not use")
    _row(rows, "shear modulus G = E / (2 (1 + nu))", G, "MPa")


def _contact_radii(ccfg, base, where, out, plots_dir):
    """Principal curvature radii (m) of the upper and lower contacts, from ellipses fitted to
    the seed sections ``contours`` (and ``lower_contours``, else the lower equals the upper).
    """
    sections = {}
    for key in ("contours", "lower_contours"):
        if key not in ccfg:
            continue
        entries = ccfg[key]
        if not isinstance(entries, list) or len(entries) != 2:
            raise UserError(f"{where}.{key}: give the two principal sections through the contact point")
        radii = []
        for k, entry in enumerate(entries):
            x, y, f = _contour_points(entry, base, f"{where}.{key}[{k}]")
            try:
                ell = fit_ellipse(x, y)
            except ValueError as exc:
                raise UserError(f"file {f}: {exc}") from None
            radii.append(ell.r_minor_vertex * 1e-3)
            _row(out.rows, f"contour {f.name}: semi-axes a, b", ell.a, "mm", f"b = {ell.b:.4f} mm")
            _row(out.rows, f"contour {f.name}: radius at contact a^2/b", ell.r_minor_vertex, "mm")
            if plots_dir is not None:
                out.plots.append(_ellipse_plot(x, y, ell, plots_dir / f"ellipse_{f.stem}.png"))
        sections[key] = tuple(radii)
    if "contours" not in sections:
        raise UserError(f"{where}: needs contours (two seed sections for the curvature radii)")
    upper = sections["contours"]
    return upper, sections.get("lower_contours", upper)


def _contour_points(entry, base, where):
    """x, y (mm) of a seed section from its CSV or photo, and the file they came from."""
    f = base / _file_of(entry, where)
    if f.suffix.lower() == ".csv":
        t = read_table(f, ["x_mm", "y_mm"])
        return t.columns["x_mm"], t.columns["y_mm"], f
    if not isinstance(entry, dict) or "pixel_size_mm" not in entry:
        raise UserError(f"{where}: a contour photo ({f.name}) needs pixel_size_mm")
    x, y = contour_from_image(f, _number(entry["pixel_size_mm"], f"{where}.pixel_size_mm", 1e-9))
    return x, y, f


def _add_piles(pcfg, raw_path, out, plots_dir):
    """Section ``piles``: one target angle per name, the mean over its photos."""
    if not isinstance(pcfg, dict) or not pcfg:
        raise UserError(f"file {raw_path}, key piles: expected a mapping of target name -> photos")
    base = raw_path.parent
    for name, spec in pcfg.items():
        where = f"file {raw_path}, key piles.{name}"
        _check_keys(spec, _PILE_KEYS, where)
        photos = spec.get("photos")
        if not isinstance(photos, list) or not photos:
            raise UserError(f"{where}.photos: expected a list of image files")
        kind = spec.get("kind", "cone")
        if kind not in ("cone", "slope"):
            raise UserError(f"{where}.kind: {kind!r}; allowed: cone, slope")
        px_mm = spec.get("pixel_size_mm")
        px = None if px_mm is None else _number(px_mm, where + ".pixel_size_mm", 1e-12) * 1e-3
        lim = spec.get("slope_limits_mm")
        if lim is not None:
            lim = [_number(v, where + ".slope_limits_mm") for v in lim]
            lim = [v * 1e-3 for v in lim] if px is not None else lim
        kw = dict(pixel_size=px, dark_pile=spec.get("dark_pile"), kind=kind,
                  apex_exclude=_number(spec.get("apex_exclude", 0.15), where + ".apex_exclude", 0.0, 0.9),
                  toe_exclude=_number(spec.get("toe_exclude", 0.15), where + ".toe_exclude", 0.0, 0.9),
                  floor_row=spec.get("floor_row"), slope_limits=lim,
                  median_size=int(spec.get("median_size", 5)))
        angles = []
        for photo in photos:
            f = base / str(photo)
            try:
                res = measure_pile_angle_image(f, **kw)
            except ValueError as exc:
                msg = str(exc)
                raise UserError(msg if str(f) in msg else f"file {f}: {msg}") from None
            angles.append(res.angle)
            if plots_dir is not None:
                out.plots.append(save_angle_figure(res, plots_dir / f"angle_{name}_{Path(photo).stem}.png"))
        est = summarize(angles, "deg")
        key = name if str(name).endswith("_deg") else f"{name}_deg"
        out.targets[key] = dict(est.to_yaml(ci=False), kind=kind, photos=[str(p) for p in photos],
                                angles=[_round(a) for a in angles])
        _row(out.rows, f"target {key[:-4]} ({kind})", est, "deg", f"{len(photos)} photo(s)")

"""Pile angles the way the lab measures them, on simulated spheres and on photos alike.

The lab photographs a pile from the side, binarises the photo, takes the upper boundary of
the pile's silhouette and fits a straight line to each flank; the angle of a line against
the horizontal is the angle of that flank.  This module does exactly that, with one code
path for both sources of data:

* :func:`measure_pile_angle` renders a side view of DEM spheres (each sphere projects to a
  disk) into a binary image at a chosen pixel size, for one or several viewing azimuths;
* :func:`measure_pile_angle_image` binarises a photo (median filter, grey, Otsu threshold);

and both hand the binary image to the same functions: :func:`largest_component`,
:func:`upper_boundary` and :func:`fit_flanks`.  :func:`save_angle_figure` draws the
silhouette with the fitted lines so that a user can see what the number rests on.

Geometry of a view.  A camera looking horizontally along the azimuth ``az`` (degrees from +x
towards +y) sees the horizontal coordinate ``s = (p - c) . (sin az, -cos az, 0)`` (to the
right in the image) and the height ``z - floor_z`` (up).  ``az = 90`` looks along +y and
shows +x to the right.

Flank windows.  On each side the flank runs from the apex ``s_a`` to the toe ``s_t``: the
outermost column whose boundary is higher than ``toe_level`` times the pile height.  The fit
uses the columns whose horizontal distance from the apex lies between ``apex_exclude`` and
``1 - toe_exclude`` of that flank width, i.e. the rounded top and the spread-out foot are
left out.  The window is set on the horizontal coordinate, not on the height, so that the
selection does not depend on the noisy quantity being fitted.

Units: SI metres for spheres; pixels for photos unless a ``pixel_size`` (metres per pixel)
is given.  Angles are in degrees.  This module imports only numpy, scipy and matplotlib
(Pillow for photos).
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
from scipy import ndimage

__all__ = [
    "FlankFit",
    "ViewFit",
    "PileAngle",
    "measure_pile_angle",
    "measure_pile_angle_image",
    "render_silhouette",
    "load_grey_image",
    "binarize_image",
    "otsu_threshold",
    "largest_component",
    "upper_boundary",
    "fit_flanks",
    "save_angle_figure",
    "angle_figure_png",
]

_KINDS = ("cone", "slope")


class _DictLike:
    """Dict-style read access (``result["angle"]``) on a dataclass."""

    def __getitem__(self, key):
        if key not in self.keys():
            raise KeyError(key)
        return getattr(self, key)

    def keys(self):
        return [f.name for f in fields(self) if not f.name.startswith("_")]

    def get(self, key, default=None):
        return getattr(self, key) if key in self.keys() else default

    def as_dict(self):
        out = {}
        for k in self.keys():
            v = getattr(self, k)
            if isinstance(v, _DictLike):
                v = v.as_dict()
            elif isinstance(v, dict):
                v = {kk: (vv.as_dict() if isinstance(vv, _DictLike) else vv) for kk, vv in v.items()}
            elif isinstance(v, list):
                v = [vv.as_dict() if isinstance(vv, _DictLike) else vv for vv in v]
            out[k] = v
        return out


@dataclass
class FlankFit(_DictLike):
    """A least-squares line ``height = intercept + slope * s`` over one flank.

    ``angle`` (deg) is ``atan(|slope|)``; ``angle_se`` its standard error from the fit;
    ``s_range`` the horizontal window fitted; ``n_points`` the boundary columns used.
    Lengths are in the unit of the view (metres, or pixels for a photo without pixel size).
    """

    side: str
    angle: float
    angle_se: float
    slope: float
    intercept: float
    s_range: tuple
    n_points: int
    rms_residual: float


@dataclass
class ViewFit(_DictLike):
    """One side view: its angle (mean of its flanks), the flanks, and the picture behind them.

    ``image`` is the binary silhouette (row 0 on top) after keeping the largest connected
    component; ``extent`` = (s_left, s_right, h_bottom, h_top) of that image in the view's
    length unit, heights measured from the floor.  ``boundary_s``/``boundary_h`` are the
    column centres and upper-boundary heights (NaN where a column is empty).
    """

    azimuth: float | None
    angle: float
    flanks: dict
    apex_s: float
    height: float
    base_height: float
    boundary_s: np.ndarray = field(repr=False)
    boundary_h: np.ndarray = field(repr=False)
    image: np.ndarray = field(repr=False)
    extent: tuple = field(repr=False)


@dataclass
class PileAngle(_DictLike):
    """Result of a pile-angle measurement.

    ``angle`` (deg) is the mean over views of each view's flank mean; ``sd`` (deg) is the
    sample standard deviation over views when there are several (``sd_of == "views"``), over
    the two flanks of a single cone view (``"flanks"``), or the standard error of the single
    fitted line of a one-view slope (``"fit"``).  ``angles_by_view`` maps azimuth (or
    ``None``) to the view angle, ``flank_angles`` lists every flank angle.
    """

    angle: float
    sd: float
    n: int
    sd_of: str
    kind: str
    unit: str
    views: list = field(repr=False)
    angles_by_view: dict = field(default_factory=dict)
    flank_angles: list = field(default_factory=list)
    source: str = ""


# --------------------------------------------------------------------------------------
# rendering spheres into a side-view silhouette

def render_silhouette(s, z, r, pixel_size, *, floor_z=0.0):
    """Binary side view of disks (centres ``s``, ``z``; radii ``r``) above ``floor_z``.

    A pixel is filled when its centre lies inside a disk.  Returns ``(image, s0, h_top)``:
    image row 0 is the top; column ``j`` is centred at ``s0 + (j + 0.5) * pixel_size`` and
    row ``i`` at height ``h_top - (i + 0.5) * pixel_size`` above the floor.  Vectorised with
    numpy over a stencil of the largest disk, in chunks to bound memory.
    """
    s = np.asarray(s, float)
    z = np.asarray(z, float) - float(floor_z)
    r = np.asarray(r, float)
    px = float(pixel_size)
    s0 = float(np.min(s - r)) - px
    s1 = float(np.max(s + r)) + px
    h_top = float(np.max(z + r)) + px
    if h_top <= 0.0:
        raise ValueError("every sphere lies below the floor (floor_z too high?)")
    ncol = int(np.ceil((s1 - s0) / px))
    nrow = int(np.ceil(h_top / px))
    image = np.zeros((nrow, ncol), dtype=bool)
    k = int(np.ceil(float(np.max(r)) / px)) + 1
    off = np.arange(-k, k + 1)
    # index of the pixel containing each centre
    jc = np.floor((s - s0) / px).astype(np.int64)
    ic = np.floor((h_top - z) / px).astype(np.int64)
    chunk = max(1, 2_000_000 // (off.size**2))
    for a in range(0, s.size, chunk):
        b = slice(a, a + chunk)
        jj = jc[b, None, None] + off[None, None, :]
        ii = ic[b, None, None] + off[None, :, None]
        ds = s0 + (jj + 0.5) * px - s[b, None, None]
        dz = (h_top - (ii + 0.5) * px) - z[b, None, None]
        inside = (ds * ds + dz * dz <= (r[b, None, None]) ** 2)
        inside &= (ii >= 0) & (ii < nrow) & (jj >= 0) & (jj < ncol)
        image[np.broadcast_to(ii, inside.shape)[inside], np.broadcast_to(jj, inside.shape)[inside]] = True
    return image, s0, h_top


# --------------------------------------------------------------------------------------
# shared image steps

def largest_component(mask):
    """The largest 8-connected component of a binary image (empty input gives empty output)."""
    mask = np.asarray(mask, dtype=bool)
    labels, n = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
    if n == 0:
        return mask.copy()
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    return labels == int(np.argmax(sizes))


def upper_boundary(mask):
    """Row index (from the top) of the highest filled pixel of each column; -1 where empty."""
    mask = np.asarray(mask, dtype=bool)
    any_ = mask.any(axis=0)
    top = np.argmax(mask, axis=0)
    return np.where(any_, top, -1)


def _line_fit(s, h):
    """Least squares ``h = c + m s``; returns m, c, se(m), rms residual."""
    n = s.size
    sm, hm = s.mean(), h.mean()
    sxx = np.sum((s - sm) ** 2)
    m = np.sum((s - sm) * (h - hm)) / sxx
    c = hm - m * sm
    res = h - (c + m * s)
    rms = float(np.sqrt(np.mean(res**2)))
    se = float(np.sqrt(np.sum(res**2) / max(n - 2, 1) / sxx))
    return float(m), float(c), se, rms


def fit_flanks(s, h, *, kind="cone", apex_exclude=0.15, toe_exclude=0.15, toe_level=0.05,
               apex_s=None, slope_limits=None, base_height=None, min_points=5, source="pile",
               crest_level=0.95):
    """Fit straight lines to the flank(s) of an upper boundary ``h(s)`` (NaN where empty).

    ``kind="cone"``: two flanks, left and right of the apex (``apex_s``, or the median ``s``
    of the columns within 5 % of the top).  ``kind="slope"``: one flank, fitted between
    ``slope_limits`` (s_min, s_max) if given, else from the crest to the toe trimmed by
    ``apex_exclude`` at the crest and ``toe_exclude`` at the toe (fractions of the crest-toe
    width).  The high end is the half of the boundary with the larger mean height; the crest
    is the column within ``crest_level`` of the top that lies farthest towards the low end,
    so a flat top beyond it (the undisturbed fill of a seed box) is left out; the toe is the
    outermost column on the low side above ``toe_level`` of the height.  ``base_height``
    is the floor level (default: the lowest boundary point).  Returns
    ``(flanks, apex_s, height, base)`` with ``flanks`` a dict side -> :class:`FlankFit`.
    """
    s = np.asarray(s, float)
    h = np.asarray(h, float)
    ok = np.isfinite(h)
    if ok.sum() < min_points:
        raise ValueError(f"{source}: no pile found (fewer than {min_points} boundary columns)")
    base = float(np.nanmin(h)) if base_height is None else float(base_height)
    hh = h - base
    H = float(np.nanmax(hh))
    if not H > 0:
        raise ValueError(f"{source}: no pile found (the boundary is flat)")
    flanks = {}

    def one(side, sel):
        if sel.sum() < min_points:
            raise ValueError(f"{source}: the {side} flank has only {int(sel.sum())} boundary columns "
                             f"in its fit window (need {min_points}); the pile is too small in the "
                             "image or the exclusion fractions are too large")
        m, c, se, rms = _line_fit(s[sel], h[sel])
        oriented = m if side == "left" else -m if side == "right" else abs(m)
        ang = float(np.degrees(np.arctan(oriented)))
        se_ang = float(np.degrees(se / (1.0 + m * m)))
        flanks[side] = FlankFit(side, ang, se_ang, m, c, (float(s[sel].min()), float(s[sel].max())),
                                int(sel.sum()), rms)

    if kind == "cone":
        if apex_s is None:
            top = ok & (hh >= 0.95 * H)
            apex_s = float(np.median(s[top]))
        pile = ok & (hh > toe_level * H)
        for side, sign in (("left", -1.0), ("right", 1.0)):
            on_side = pile & (sign * (s - apex_s) > 0)
            if not on_side.any():
                raise ValueError(f"{source}: no {side} flank found (apex at the image edge?)")
            width = float(np.max(sign * (s[on_side] - apex_s)))
            d = sign * (s - apex_s)
            sel = ok & (d >= apex_exclude * width) & (d <= (1.0 - toe_exclude) * width)
            one(side, sel)
    elif kind == "slope":
        if slope_limits is not None:
            lo, hi = sorted(float(v) for v in slope_limits)
            sel = ok & (s >= lo) & (s <= hi)
            crest = None
        else:
            pile = ok & (hh > toe_level * H)
            sp = s[pile]
            lo, hi = float(sp.min()), float(sp.max())
            w = hi - lo
            # which end is high: compare mean heights of the two halves
            left_high = np.nanmean(hh[pile & (s < lo + w / 2)]) > np.nanmean(hh[pile & (s >= lo + w / 2)])
            # crest: the column within crest_level of the top lying farthest towards the low
            # end (a flat top left of it, as in a seed box, is not part of the slope); toe: the
            # outermost column above toe_level on the low side
            top = ok & (hh >= crest_level * H)
            crest = float(s[top].max()) if left_high else float(s[top].min())
            toe = hi if left_high else lo
            width = abs(toe - crest)
            d = (s - crest) if left_high else (crest - s)
            sel = ok & (d >= apex_exclude * width) & (d <= (1.0 - toe_exclude) * width)
        one("slope", sel)
        if apex_s is None:
            apex_s = crest if crest is not None else float(s[ok][np.argmax(hh[ok])])
    else:
        raise ValueError(f"kind must be one of {_KINDS}, got {kind!r}")
    return flanks, float(apex_s), H, base


def _view_from_mask(mask, *, s0, h_top, px, azimuth, kind, apex_exclude, toe_exclude, toe_level,
                    apex_s, slope_limits, base_height, source, crest_level=0.95):
    """Largest component -> upper boundary -> flank fit, for one binary side view."""
    comp = largest_component(mask)
    if not comp.any():
        raise ValueError(f"{source}: no pile found (the binary image is empty)")
    top = upper_boundary(comp)
    ncol = comp.shape[1]
    s = s0 + (np.arange(ncol) + 0.5) * px
    h = np.where(top >= 0, h_top - (top + 0.5) * px, np.nan)
    flanks, apex, H, base = fit_flanks(
        s, h, kind=kind, apex_exclude=apex_exclude, toe_exclude=toe_exclude, toe_level=toe_level,
        apex_s=apex_s, slope_limits=slope_limits, base_height=base_height, source=source,
        crest_level=crest_level)
    angle = float(np.mean([f.angle for f in flanks.values()]))
    extent = (s0, s0 + ncol * px, h_top - comp.shape[0] * px, h_top)
    return ViewFit(azimuth, angle, flanks, apex, H, base, s, h, comp, extent)


def _summarise(views, kind, unit, source):
    by_view = {v.azimuth: v.angle for v in views}
    flank_angles = [f.angle for v in views for f in v.flanks.values()]
    vals = np.array([v.angle for v in views])
    if len(views) > 1:
        sd, sd_of = float(np.std(vals, ddof=1)), "views"
    elif len(flank_angles) > 1:
        sd, sd_of = float(np.std(flank_angles, ddof=1)), "flanks"
    else:
        sd, sd_of = float(next(iter(views[0].flanks.values())).angle_se), "fit"
    return PileAngle(float(vals.mean()), sd, len(views), sd_of, kind, unit, views, by_view,
                     flank_angles, source)


def _check_common(kind, apex_exclude, toe_exclude, toe_level, crest_level=0.95):
    if kind not in _KINDS:
        raise ValueError(f"kind must be one of {_KINDS}, got {kind!r}")
    if not (0.0 < float(crest_level) <= 1.0):
        raise ValueError(f"crest_level must be in (0, 1], got {crest_level!r}")
    for name, v in (("apex_exclude", apex_exclude), ("toe_exclude", toe_exclude), ("toe_level", toe_level)):
        if not (0.0 <= float(v) < 1.0):
            raise ValueError(f"{name} must be in [0, 1), got {v!r}")
    if apex_exclude + toe_exclude >= 1.0:
        raise ValueError(f"apex_exclude + toe_exclude must be < 1, got {apex_exclude} + {toe_exclude}")


# --------------------------------------------------------------------------------------
# public measurements

def measure_pile_angle(positions, radii, *, pixel_size=None, azimuths=None, axis_center=None,
                       apex_exclude=0.15, toe_exclude=0.15, toe_level=0.05, floor_z=0.0,
                       kind="cone", slope_limits=None, image_path=None, crest_level=0.95):
    """Angle of a pile of spheres, measured on rendered side views like a lab photo.

    Parameters
    ----------
    positions : (N, 3) array, sphere centres in metres.
    radii : scalar or (N,) array, sphere radii in metres (> 0).
    pixel_size : metres per pixel of the rendered views; default half the median radius.
    azimuths : viewing directions in degrees (from +x towards +y).  Default (0, 45, 90, 135)
        for a cone (views 180 deg apart are mirror images) and (90,) for a slope.
    axis_center : (x, y) of the pile axis.  Cone: default the centroid of the spheres; it is
        the origin of ``s`` and, when given, the split between left and right flank (otherwise
        the apex found on the boundary).  Slope: default (0, 0) so that ``s`` is the world
        coordinate along the image (x for azimuth 90).
    apex_exclude, toe_exclude : fractions of each flank's horizontal width (apex to toe) left
        out of the fit at the apex and at the toe.
    toe_level : a column belongs to the pile if its boundary is above this fraction of the
        pile height (defines the toe).
    floor_z : height of the floor (the plate the pile stands on); heights are measured from it.
    kind : "cone" (two flanks per view, averaged) or "slope" (one flank, e.g. the free surface
        left in a seed box).
    slope_limits : (s_min, s_max) in metres, the horizontal window of a slope fit; default
        the crest-to-toe window of :func:`fit_flanks` (``crest_level``, exclusions).
    crest_level : slope only: the crest is the column within this fraction of the top lying
        farthest towards the low end (see :func:`fit_flanks`).
    image_path : if given, :func:`save_angle_figure` writes the views and fits there (PNG).

    Returns a :class:`PileAngle` (dict-like: ``result["angle"]``, ``result["sd"]``).
    """
    _check_common(kind, apex_exclude, toe_exclude, toe_level, crest_level)
    P = np.asarray(positions, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3:
        raise ValueError(f"positions must be an (N, 3) array, got shape {P.shape}")
    if P.shape[0] == 0:
        raise ValueError("positions is empty: no spheres to measure")
    if not np.all(np.isfinite(P)):
        raise ValueError("positions contain NaN or infinite values")
    R = np.broadcast_to(np.asarray(radii, dtype=float), (P.shape[0],)).copy() if np.ndim(radii) == 0 \
        else np.asarray(radii, dtype=float)
    if R.shape != (P.shape[0],):
        raise ValueError(f"radii must be a scalar or have shape ({P.shape[0]},), got {R.shape}")
    if not np.all(np.isfinite(R)) or np.any(R <= 0.0):
        bad = int(np.flatnonzero(~(np.isfinite(R) & (R > 0)))[0])
        raise ValueError(f"radii must be finite and > 0; sphere {bad} has radius {R[bad]!r}")
    px = 0.5 * float(np.median(R)) if pixel_size is None else float(pixel_size)
    if not px > 0:
        raise ValueError(f"pixel_size must be > 0, got {pixel_size!r}")
    if azimuths is None:
        azimuths = (0.0, 45.0, 90.0, 135.0) if kind == "cone" else (90.0,)
    azimuths = [float(a) for a in np.atleast_1d(azimuths)]
    if not azimuths:
        raise ValueError("azimuths is empty")
    if axis_center is None:
        cx, cy = (P[:, 0].mean(), P[:, 1].mean()) if kind == "cone" else (0.0, 0.0)
        split = None
    else:
        cx, cy = (float(v) for v in axis_center)
        split = 0.0 if kind == "cone" else None
    views = []
    for az in azimuths:
        a = np.radians(az)
        s = (P[:, 0] - cx) * np.sin(a) - (P[:, 1] - cy) * np.cos(a)
        above = P[:, 2] + R > floor_z
        if not above.any():
            raise ValueError(f"every sphere lies below floor_z = {floor_z}")
        mask, s0, h_top = render_silhouette(s[above], P[above, 2], R[above], px, floor_z=floor_z)
        views.append(_view_from_mask(
            mask, s0=s0, h_top=h_top, px=px, azimuth=az, kind=kind, apex_exclude=apex_exclude,
            toe_exclude=toe_exclude, toe_level=toe_level, apex_s=split, slope_limits=slope_limits,
            base_height=0.0, source=f"spheres, azimuth {az:g} deg", crest_level=crest_level))
    result = _summarise(views, kind, "m", f"{P.shape[0]} spheres")
    if image_path is not None:
        save_angle_figure(result, image_path)
    return result


def otsu_threshold(values, bins=256):
    """Otsu's threshold of grey values: maximises the between-class variance of a histogram.

    Returns a value t; the classes are ``values <= t`` and ``values > t``.  Raises
    ValueError when all values are equal (nothing to separate).
    """
    v = np.asarray(values, dtype=float).ravel()
    lo, hi = float(v.min()), float(v.max())
    if not hi > lo:
        raise ValueError("the image has a single grey level: nothing to separate")
    hist, edges = np.histogram(v, bins=bins, range=(lo, hi))
    p = hist.astype(float) / hist.sum()
    centres = 0.5 * (edges[:-1] + edges[1:])
    w0 = np.cumsum(p)
    mu = np.cumsum(p * centres)
    mu_t = mu[-1]
    w1 = 1.0 - w0
    with np.errstate(divide="ignore", invalid="ignore"):
        between = (mu_t * w0 - mu) ** 2 / (w0 * w1)
    between[~np.isfinite(between)] = -1.0
    k = int(np.argmax(between))
    return float(edges[k + 1])


def load_grey_image(path_or_array, *, median_size=5):
    """Grey image (float, 0..255 scale for 8-bit input) after a median filter.

    Accepts a path (PNG, JPEG, anything Pillow reads) or an array (H, W) or (H, W, 3|4).
    The median filter (``median_size`` pixels square, 0 or 1 to skip) is applied to each
    colour channel, then the channels are combined to luminance (ITU-R 601 weights).
    """
    if isinstance(path_or_array, (str, Path)):
        from PIL import Image, UnidentifiedImageError

        path = Path(path_or_array)
        try:
            with Image.open(path) as im:
                im = im.convert("RGB") if im.mode not in ("L", "I;16", "I", "F") else im
                arr = np.asarray(im, dtype=float)
        except FileNotFoundError:
            raise ValueError(f"{path}: file not found") from None
        except (UnidentifiedImageError, OSError) as exc:
            raise ValueError(f"{path}: not an image Pillow can read ({exc})") from None
    else:
        arr = np.asarray(path_or_array, dtype=float)
    if arr.ndim == 3 and arr.shape[2] == 4:
        arr = arr[:, :, :3]
    if arr.ndim not in (2, 3) or (arr.ndim == 3 and arr.shape[2] != 3) or min(arr.shape[:2]) < 3:
        raise ValueError(f"image must be (H, W) or (H, W, 3), got shape {arr.shape}")
    if median_size and median_size > 1:
        size = (median_size, median_size) + ((1,) if arr.ndim == 3 else ())
        arr = ndimage.median_filter(arr, size=size, mode="nearest")
    if arr.ndim == 3:
        arr = arr @ np.array([0.299, 0.587, 0.114])
    return arr


def binarize_image(grey, *, dark_pile=None, threshold=None):
    """Binary mask of the object (True) from a grey image, Otsu threshold unless given.

    ``dark_pile=None`` decides the polarity from the top row, taken to be background: the
    object is the class the top row mostly does not belong to.
    """
    t = otsu_threshold(grey) if threshold is None else float(threshold)
    dark = grey <= t
    if dark_pile is None:
        dark_pile = bool(np.mean(dark[0]) < 0.5)
    return dark if dark_pile else ~dark


def measure_pile_angle_image(path_or_array, *, pixel_size=None, dark_pile=None, kind="cone",
                             apex_exclude=0.15, toe_exclude=0.15, toe_level=0.05, floor_row=None,
                             slope_limits=None, median_size=5, threshold=None, image_path=None,
                             crest_level=0.95):
    """Angle of a pile in a side photo (or a grey/RGB array), by the same fit as the spheres.

    Expected input: the camera level with the pile base and looking horizontally, the whole
    pile in view with background above and beside it (the top row of the image must be
    background), the pile standing on the bottom of the image or on a floor line.  The floor
    is row ``floor_row`` (counted from the top; rows below it are ignored) if given, else the
    lowest point of the pile's upper boundary, which is the bottom of the image when the pile
    touches it, or the top of a plate of the pile's colour that spans the image.

    In short, it expects: a PNG or JPEG (anything Pillow reads; 8- or 16-bit grey, RGB or
    RGBA) or an array (H, W) / (H, W, 3), of a dark pile on a light background or the
    reverse, with a contrast Otsu's threshold can split (the pile a clearly different grey
    from the background, no strong shadows or reflections of the pile's grey in the
    background), the camera axis horizontal (no perspective correction is made), a
    resolution of at least a few pixels per particle, cropped to the pile and its floor
    (device edges, rulers and labels outside the frame or of the background's grey).  For a
    seed-box slope (``kind="slope"``) crop to the inside of the box, the side wall of the box
    being the background, with the slope's crest and toe in view; the box's floor is the
    image bottom or ``floor_row``.  ``pixel_size`` (metres per pixel, from a scale in the
    photo) only changes the unit of the lengths, not the angle.

    Steps: median filter (``median_size``) of each channel, grey, Otsu threshold (or
    ``threshold``), polarity from ``dark_pile`` (True: dark pile on light background; False:
    the reverse; None: decided from the top row), largest connected component, upper boundary,
    flank fit (:func:`fit_flanks`; ``kind``, exclusions and ``slope_limits`` as in
    :func:`measure_pile_angle`, lengths in pixels or, with ``pixel_size`` in metres per pixel, in metres).

    Raises ValueError naming the file when no pile can be found.
    """
    _check_common(kind, apex_exclude, toe_exclude, toe_level, crest_level)
    name = str(path_or_array) if isinstance(path_or_array, (str, Path)) else "image array"
    grey = load_grey_image(path_or_array, median_size=median_size)
    if floor_row is not None:
        floor_row = int(floor_row)
        if not (2 < floor_row <= grey.shape[0]):
            raise ValueError(f"{name}: floor_row {floor_row} outside the image (1..{grey.shape[0]})")
        grey = grey[:floor_row]
    try:
        mask = binarize_image(grey, dark_pile=dark_pile, threshold=threshold)
    except ValueError as exc:
        raise ValueError(f"{name}: no pile found ({exc})") from None
    comp = largest_component(mask)
    nrow, ncol = comp.shape
    if not comp.any():
        raise ValueError(f"{name}: no pile found (nothing on the pile side of the threshold)")
    if comp[0].any():
        raise ValueError(f"{name}: no pile found: the object touches the top of the image "
                         "(the top row must be background; crop the photo or set dark_pile)")
    rows = np.flatnonzero(comp.any(axis=1))
    cols = np.flatnonzero(comp.any(axis=0))
    if rows.size < 5 or cols.size < 10:
        raise ValueError(f"{name}: no pile found (largest object is only {cols.size} x {rows.size} pixels)")
    px = 1.0 if pixel_size is None else float(pixel_size)
    if not px > 0:
        raise ValueError(f"pixel_size must be > 0, got {pixel_size!r}")
    try:
        view = _view_from_mask(
            comp, s0=0.0, h_top=nrow * px, px=px, azimuth=None, kind=kind, apex_exclude=apex_exclude,
            toe_exclude=toe_exclude, toe_level=toe_level, apex_s=None, slope_limits=slope_limits,
            base_height=None, source=name, crest_level=crest_level)
    except ValueError as exc:
        msg = str(exc)
        raise ValueError(msg if msg.startswith(name) else f"{name}: {msg}") from None
    result = _summarise([view], kind, "px" if pixel_size is None else "m", name)
    if image_path is not None:
        save_angle_figure(result, image_path)
    return result


# --------------------------------------------------------------------------------------
# figure

def save_angle_figure(result, path, *, dpi=120):
    """PNG of each view's silhouette with its boundary, fitted lines and angles (matplotlib Agg).

    ``path``: a file name or a writable binary file object.  Returns the path (or the object).
    """
    fig = _angle_figure(result)
    if hasattr(path, "write"):
        fig.savefig(path, dpi=dpi, format="png")
        return path
    fig.savefig(str(path), dpi=dpi, format="png")
    return Path(path)


def angle_figure_png(result, *, dpi=100) -> bytes:
    """The figure of :func:`save_angle_figure` as PNG bytes (for a lab test's result)."""
    import io

    buf = io.BytesIO()
    save_angle_figure(result, buf, dpi=dpi)
    return buf.getvalue()


def _angle_figure(result):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    views = result.views if isinstance(result, PileAngle) else result["views"]
    unit = result["unit"]
    scale, label = (1e3, "mm") if unit == "m" else (1.0, unit)
    n = len(views)
    ncol = min(n, 2)
    nrow = int(np.ceil(n / ncol))
    fig = Figure(figsize=(6.0 * ncol, 3.6 * nrow))
    FigureCanvasAgg(fig)
    for k, v in enumerate(views):
        ax = fig.add_subplot(nrow, ncol, k + 1)
        ext = tuple(scale * e for e in v.extent)
        ax.imshow(v.image, cmap="Greys", extent=ext, origin="upper", aspect="equal",
                  interpolation="nearest", vmin=0, vmax=1.6)
        ok = np.isfinite(v.boundary_h)
        ax.plot(scale * v.boundary_s[ok], scale * v.boundary_h[ok], color="tab:blue", lw=0.8)
        for f in v.flanks.values():
            xs = np.array(f.s_range)
            ax.plot(scale * xs, scale * (f.intercept + f.slope * xs), color="tab:red", lw=2.0)
            # the line continued faintly over the excluded apex/toe parts
            xe = np.array([v.extent[0], v.extent[1]])
            ax.plot(scale * xe, scale * (f.intercept + f.slope * xe), color="tab:red", lw=0.6, ls="--")
            xm = xs.mean()
            ax.annotate(f"{f.side}: {f.angle:.2f}\u00b0", (scale * xm, scale * (f.intercept + f.slope * xm)),
                        xytext=(-8 * np.sign(f.slope) if f.side != "slope" else 0, 14),
                        textcoords="offset points", color="tab:red",
                        ha="right" if f.slope > 0 else "left")
        ax.set_xlim(ext[0], ext[1])
        ax.set_ylim(ext[2], ext[3] + 0.15 * (ext[3] - ext[2]))
        az = "" if v.azimuth is None else f"azimuth {v.azimuth:g}\u00b0, "
        ax.set_title(f"{az}angle {v.angle:.2f}\u00b0", fontsize=10)
        ax.set_xlabel(f"horizontal ({label})")
        ax.set_ylabel(f"height above floor ({label})")
    angle = result["angle"]
    sd = result["sd"]
    fig.suptitle(f"{result['kind']} angle {angle:.2f} \u00b1 {sd:.2f}\u00b0 (sd of {result['sd_of']}), "
                 f"{result['source']}", fontsize=10)
    fig.tight_layout()
    return fig

"""The simulation: materials, walls, particles, the step pipeline and its recorders.

Reads like a lab protocol::

    sim = dem.Simulation(gravity=(0, 0, -9.81))
    seed = sim.add_material("seed", density=1063.0, shear_modulus=1.32e7, poisson=0.19)
    sim.set_interaction(seed, seed, restitution=0.3, friction=0.4, rolling_friction=0.05)
    sim.add_spheres(seed, positions=P, radii=R)
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), seed)
    sim.set_time_step(fraction=0.2)
    sim.run_until_settled(max_time=1.0)

SI units throughout.  Positions, velocities and the other per-particle arrays are in
insertion order.  ``print(sim)`` shows the step pipeline.
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass

import numpy as np

from dem.contact_model import ContactModel
from dem.errors import DemInputError
from dem.kernels import contact_loops as _cl
from dem.kernels import energy as _energy
from dem.kernels import bonds as _kb
from dem.kernels import walls as _kw
from dem.kernels.bonds import N_BOND_PARAMS
from dem.materials import Interaction, Material, pair_table, rayleigh_time
from dem.walls import Geometry, Wall

# the Rayleigh time bounds the stable step: a larger step is refused, not warned about (for
# a clump member, its Rayleigh time scaled to the mass its contacts move: Simulation.step_limit)
MAX_RAYLEIGH_FRACTION = 1.0
_KW = _cl.MAX_WALL_CONTACTS
# A fast sphere's share of the skin covers its speed for this many steps (Simulation's
# skin_steps): on the full seed box of Study B, 25-100 steps rebuild the lists every 22-45
# steps instead of every 12 (the few seeds falling fast no longer set the pace for all), and
# a step takes 0.8-0.9 of the time; the gain levels off (docs/performance.md, "Per-sphere skins")
SKIN_STEPS = 50.0
# bonds: parameter columns of the kernel (dem/kernels/bonds.py); the largest step allowed
# is the estimated critical step of the bond springs (see Simulation.bond_critical_time_step)
_BOND_NPAR = N_BOND_PARAMS
BOND_STEP_FRACTION = 0.5     # set_time_step's default share of the bond critical step
# per-sphere and per-clump state rows (remove and sort_spatially move them together)
_SPHERE_ARRAYS = ("_pos", "_vel", "_omg", "_rad", "_mass", "_inertia", "_mat", "_force",
                  "_torque", "_rollm", "_pos_build", "_wslot", "_wnslot", "_whist", "_rel",
                  "_roff")
_BODY_ARRAYS = ("_bpos", "_bvel", "_bang", "_bquat", "_bqt", "_bmass", "_binert", "_bforce",
                "_btorque", "_broll")


def _number(value, name: str, unit: str) -> float:
    """value as a float, or a DemInputError that names it (not a bare ValueError)."""
    try:
        return float(value)
    except (TypeError, ValueError):
        raise DemInputError(f"{name} = {value!r} must be a number ({unit})") from None


def _finite_height(value, message: str) -> float:
    """value as a finite float (m), or DemInputError(message.format(value))."""
    try:
        z = float(value)
    except (TypeError, ValueError):
        z = math.nan
    if not math.isfinite(z):
        raise DemInputError(message.format(value))
    return z


def _morton_key(c):
    """Morton (Z-order) key of non-negative integer cell coordinates c (N, 3), < 2^21 each:
    the bits of x, y and z interleaved (the standard magic-number bit spread)."""
    def spread(v):
        v = v.astype(np.uint64) & np.uint64(0x1FFFFF)
        for shift, mask in ((32, 0x1F00000000FFFF), (16, 0x1F0000FF0000FF),
                            (8, 0x100F00F00F00F00F), (4, 0x10C30C30C30C30C3),
                            (2, 0x1249249249249249)):
            v = (v | (v << np.uint64(shift))) & np.uint64(mask)
        return v
    return spread(c[:, 0]) | (spread(c[:, 1]) << np.uint64(1)) | (spread(c[:, 2]) << np.uint64(2))


def _compact_rows(start, keep, keep_entry):
    """A CSR list (row starts `start`) without the rows of particles not kept and without
    the entries `keep_entry` (bool per entry, or True) drops: (new start, entry mask)."""
    n = start.shape[0] - 1
    rows = np.repeat(np.arange(n), np.diff(start))
    entry = keep[rows] & keep_entry
    counts = np.bincount(rows[entry], minlength=n)[keep]
    return np.concatenate([[0], np.cumsum(counts)]).astype(np.int64), entry


@dataclass
class RunStats:
    steps: int = 0
    rebuilds: int = 0
    bonds_broken: int = 0
    removed: int = 0          # spheres taken out by Simulation.remove
    sphere_steps: int = 0     # sum over steps of the spheres simulated (removals change it)
    wall_seconds: float = 0.0


def _read_only(a: np.ndarray) -> np.ndarray:
    """A read-only copy: ``sim.positions[i] = x`` would otherwise change a copy and nothing
    else; assign the whole array (``sim.positions = P``) to change the state."""
    c = a.copy()
    c.flags.writeable = False
    return c


class Simulation:
    """A DEM simulation of spheres, rigid clumps of spheres (multi-sphere seeds) and walls.

    gravity: (3,) m/s^2.  skin: Verlet skin of the neighbour lists (m); default half the
    smallest particle radius at the first run.  skin_steps: at each list build a sphere
    takes half the skin, or if it moves fast its speed times this many steps, up to two
    skins, as its own share of the skin (0: half the skin for every sphere); the
    lists then last longer while a few seeds fall fast, and the forces are the same (the
    lists hold every touching pair either way).  contact_model: a :class:`ContactModel`;
    the rolling law may instead be named per interaction (all must agree).  threads: number
    of Numba threads (default: Numba's setting).
    """

    def __init__(self, gravity=(0.0, 0.0, -9.81), skin: float | None = None,
                 contact_model: ContactModel | None = None, threads: int | None = None,
                 skin_steps: float = SKIN_STEPS):
        g = np.asarray(gravity, dtype=float).reshape(-1)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise DemInputError(f"gravity must be three finite numbers (m/s^2), got {gravity!r}")
        self.gravity = g
        if skin is not None and not (float(skin) > 0):
            raise DemInputError(f"skin = {skin!r} must be > 0 (m)")
        self.skin = None if skin is None else float(skin)
        self.skin_steps = skin_steps
        self._model = contact_model
        self._model_from_interaction: str | None = None
        self.threads = threads
        self.materials: list[Material] = []
        self.interactions: dict[tuple[int, int], Interaction] = {}
        self.walls: list[Wall] = []
        self.time = 0.0
        self._dt: float | None = None
        self.stats = RunStats()
        self.recorders: list[list] = []     # [interval s, callback, next time s]
        self.history: dict[str, list] = {}
        n = 0
        self._pos = np.zeros((n, 3))
        self._vel = np.zeros((n, 3))
        self._omg = np.zeros((n, 3))
        self._rad = np.zeros(n)
        self._mass = np.zeros(n)
        self._inertia = np.zeros(n)
        self._mat = np.zeros(n, np.int64)
        self._force = np.zeros((n, 3))
        self._torque = np.zeros((n, 3))
        self._rollm = np.zeros(n)           # type-A rolling resistance, N m (see torques)
        self._pos_build = np.zeros((n, 4))    # position at the last list build, 1 / h^2
        self._start = np.zeros(1, np.int64)
        self._nbr = np.zeros(0, np.int64)
        self._hist = np.zeros((0, 3))
        self._hroll = np.zeros((0, 3))
        self._wslot = np.full((n, _KW), -1, np.int64)
        self._wnslot = np.zeros(n, np.int64)
        self._whist = np.zeros((n, _KW, 3))
        self._whroll = np.zeros((0, _KW, 3))
        self._wstart = np.zeros(1, np.int64)
        self._welem = np.zeros(0, np.int64)
        self._wstate = np.zeros((0, _kw.WALL_STATE_WIDTH))
        self._wbuild = np.zeros((0, 4))
        self._wforce = np.zeros((0, 3))
        self._wtorque = np.zeros((0, 3))
        self._stats = np.zeros(4)
        # parallel bonds (see dem/kernels/bonds.py)
        self._bd_i = np.zeros(0, np.int64)
        self._bd_j = np.zeros(0, np.int64)
        self._bd_par = np.zeros((0, _BOND_NPAR))
        self._bd_state = np.zeros((0, 8))
        self._bd_flag = np.zeros(0, np.int64)
        self._bd_time = np.zeros(0)
        # clumps (see dem/kernels/bodies.py): per sphere its body (-1 free) and its centre
        # in the body frame; per body the rigid-body state
        self._body = np.zeros(0, np.int64)
        self._rel = np.zeros((0, 3))
        self._roff = np.zeros((0, 3))      # the same in the world frame (R rel)
        self._brange = np.zeros((0, 2), np.int64)
        self._bpos = np.zeros((0, 3))
        self._bvel = np.zeros((0, 3))
        self._bang = np.zeros((0, 3))
        self._bquat = np.zeros((0, 4))
        self._bqt = np.zeros((0, 4))       # principal frame -> template frame
        self._bmass = np.zeros(0)
        self._binert = np.zeros((0, 3))
        self._bforce = np.zeros((0, 3))
        self._btorque = np.zeros((0, 3))
        self._broll = np.zeros(0)
        self._checked_upto = 0
        self._forces_valid = False
        self._walls_dirty = True

    # ------------------------------------------------------------------ set-up
    def add_material(self, name: str, density: float, shear_modulus: float, poisson: float) -> Material:
        """A material: density (kg/m^3), shear modulus (Pa), Poisson's ratio in [0, 0.5)."""
        if any(m.name == name for m in self.materials):
            raise DemInputError(f"material {name!r} already exists")
        m = Material(name, density, shear_modulus, poisson, index=len(self.materials))
        self.materials.append(m)
        return m

    def _material(self, m) -> Material:
        if isinstance(m, Material) and 0 <= m.index < len(self.materials) and self.materials[m.index] is m:
            return m
        if isinstance(m, str):
            for mat in self.materials:
                if mat.name == m:
                    return mat
        raise DemInputError(f"unknown material {m!r}; materials: {[x.name for x in self.materials]}")

    def set_interaction(self, m1, m2, restitution: float, friction: float,
                        rolling_friction: float = 0.0, rolling_model: str | None = None,
                        rolling_damping: float = 0.3, rolling_lever: float = 0.0):
        """Pair coefficients of two materials: restitution in (0, 1], sliding friction >= 0,
        rolling friction >= 0; rolling_model names the rolling law (a key of
        dem.contact.rolling.ROLLING_LAWS: "constant_torque" and its lever variants
        "constant_torque_member" and "constant_torque_effective", "cdt", "epsd", "none"),
        which must be the same for every interaction;
        rolling_damping is the viscous ratio of the "epsd" law (ignored by the others);
        rolling_lever (m) the lever of the "constant_torque_fixed" law (needed by it wherever
        rolling_friction > 0, ignored by the others)."""
        a, b = self._material(m1), self._material(m2)
        inter = Interaction(restitution, friction, rolling_friction, rolling_damping,
                            rolling_lever)
        inter.validate(f"interaction {a.name}-{b.name}")
        if rolling_model is not None:
            ContactModel(rolling=rolling_model)      # validates the name
            prev = self._model_from_interaction or (self._model.rolling if self._model else None)
            if prev is not None and prev != rolling_model:
                raise DemInputError(
                    f"interaction {a.name}-{b.name}: rolling_model {rolling_model!r} differs from "
                    f"{prev!r} set before; one rolling law serves the whole simulation")
            self._model_from_interaction = rolling_model
        self.interactions[(min(a.index, b.index), max(a.index, b.index))] = inter
        self._forces_valid = False

    @property
    def contact_model(self) -> ContactModel:
        if self._model is not None:
            if self._model_from_interaction and self._model_from_interaction != self._model.rolling:
                return ContactModel(self._model.normal, self._model.tangential,
                                    self._model_from_interaction)
            return self._model
        return ContactModel(rolling=self._model_from_interaction or "constant_torque")

    @contact_model.setter
    def contact_model(self, model: ContactModel):
        if not isinstance(model, ContactModel):
            raise DemInputError("contact_model must be a dem.ContactModel")
        self._model = model
        self._model_from_interaction = None
        self._forces_valid = False

    def add_spheres(self, material, positions, radii, velocities=None, angular_velocities=None):
        """Add spheres; positions (N, 3) m, radii (N,) or one number (m), velocities (N, 3)
        m/s, angular velocities (N, 3) rad/s.  Returns their indices."""
        mat = self._material(material)
        P = np.asarray(positions, dtype=float)
        if P.ndim == 1 and P.size == 3:
            P = P.reshape(1, 3)
        if P.ndim != 2 or P.shape[1] != 3:
            raise DemInputError(f"positions must have shape (N, 3), got {P.shape}")
        n = P.shape[0]
        R = np.broadcast_to(np.asarray(radii, dtype=float), (n,)).copy() if np.ndim(radii) == 0 \
            else np.asarray(radii, dtype=float).reshape(-1)
        if R.shape != (n,):
            raise DemInputError(f"radii must have shape ({n},) to match positions, got {R.shape}")
        bad = np.flatnonzero(~(R > 0) | ~np.isfinite(R))
        if bad.size:
            raise DemInputError(f"radii must be > 0 (m): sphere {int(bad[0])} has radius {R[bad[0]]!r}")
        if not np.all(np.isfinite(P)):
            raise DemInputError("positions must be finite")

        def vec3(name, V):
            if V is None:
                return np.zeros((n, 3))
            V = np.asarray(V, dtype=float)
            V = np.broadcast_to(V, (n, 3)).copy() if V.shape == (3,) else V
            if V.shape != (n, 3) or not np.all(np.isfinite(V)):
                raise DemInputError(f"{name} must be finite with shape ({n}, 3), got {V.shape}")
            return V

        V = vec3("velocities", velocities)
        W = vec3("angular_velocities", angular_velocities)
        mass = mat.density * 4.0 / 3.0 * math.pi * R ** 3
        return self._append_spheres(mat, P, R, V, W, mass, np.full(n, -1, np.int64),
                                    np.zeros((n, 3)))

    def _append_spheres(self, mat, P, R, V, W, mass, body, rel):
        n = P.shape[0]
        first = self.n_particles
        cat = np.concatenate
        self._pos = cat([self._pos, P])
        self._vel = cat([self._vel, V])
        self._omg = cat([self._omg, W])
        self._rad = cat([self._rad, R])
        self._mass = cat([self._mass, mass])
        self._inertia = cat([self._inertia, 0.4 * mass * R ** 2])
        self._body = cat([self._body, body])
        self._rel = cat([self._rel, rel])
        self._roff = cat([self._roff, np.zeros((n, 3))])
        self._mat = cat([self._mat, np.full(n, mat.index, np.int64)])
        self._force = cat([self._force, np.zeros((n, 3))])
        self._torque = cat([self._torque, np.zeros((n, 3))])
        self._rollm = cat([self._rollm, np.zeros(n)])
        self._pos_build = cat([self._pos_build, np.column_stack([P, np.zeros(n)])])
        self._wslot = cat([self._wslot, np.full((n, _KW), -1, np.int64)])
        self._wnslot = cat([self._wnslot, np.zeros(n, np.int64)])
        self._whist = cat([self._whist, np.zeros((n, _KW, 3))])
        if self._whroll.shape[0]:
            self._whroll = cat([self._whroll, np.zeros((n, _KW, 3))])
        # the list must be rebuilt; keep the rows of old particles so their history carries
        self._start = cat([self._start, np.full(n, self._start[-1], np.int64)])
        self._wstart = cat([self._wstart, np.full(n, self._wstart[-1], np.int64)])
        self._forces_valid = False
        return np.arange(first, first + n)

    def add_clumps(self, template, material, positions, orientations=None, velocities=None,
                   angular_velocities=None, scales=None, keep_seed_mass: bool = False):
        """Add rigid clumps of a :class:`dem.SeedTemplate`.

        positions (N, 3): centres of mass, m; orientations (N, 4): unit quaternions (w, x,
        y, z) turning the template frame into the world frame (default identity);
        velocities (N, 3) m/s and angular_velocities (N, 3) rad/s of the bodies; scales
        (N,) or one number: linear scale factors of the template.  Mass and inertia are
        those of the union of the members (:meth:`SeedTemplate.mass_properties`) at the
        material's density, or at the density that keeps the real seed's mass if
        keep_seed_mass.  Returns the indices of the new clumps.
        """
        from scipy.spatial.transform import Rotation

        from dem.templates import SeedTemplate

        if not isinstance(template, SeedTemplate):
            raise DemInputError(f"template must be a dem.SeedTemplate, got {type(template).__name__}")
        mat = self._material(material)
        P = np.asarray(positions, dtype=float)
        if P.ndim == 1 and P.size == 3:
            P = P.reshape(1, 3)
        if P.ndim != 2 or P.shape[1] != 3 or not np.all(np.isfinite(P)):
            raise DemInputError(f"clump positions must be finite with shape (N, 3), got {P.shape}")
        n = P.shape[0]

        def arr(name, X, width, default):
            if X is None:
                return np.tile(np.asarray(default, float), (n, 1))
            X = np.asarray(X, dtype=float)
            X = np.broadcast_to(X, (n, width)).copy() if X.shape == (width,) else X
            if X.shape != (n, width) or not np.all(np.isfinite(X)):
                raise DemInputError(f"{name} must be finite with shape ({n}, {width}), got {X.shape}")
            return X

        Q = arr("orientations", orientations, 4, (1.0, 0.0, 0.0, 0.0))
        norm = np.linalg.norm(Q, axis=1)
        if np.any(norm < 1e-12):
            raise DemInputError("orientations must be nonzero quaternions (w, x, y, z)")
        Q = Q / norm[:, None]
        V = arr("velocities", velocities, 3, (0.0, 0.0, 0.0))
        W = arr("angular_velocities", angular_velocities, 3, (0.0, 0.0, 0.0))
        S = np.broadcast_to(np.asarray(1.0 if scales is None else scales, float), (n,)).copy() \
            if np.ndim(scales) == 0 else np.asarray(scales, float).reshape(-1)
        if S.shape != (n,) or not np.all(np.isfinite(S)) or np.any(S <= 0):
            raise DemInputError(f"scales must be > 0 with shape ({n},) or one number")
        m1, _, I1 = template.mass_properties(mat.density, keep_seed_mass)
        evals, evecs = np.linalg.eigh(I1)          # columns: principal axes, template frame
        if np.linalg.det(evecs) < 0:
            evecs[:, 2] *= -1.0
        qt = Rotation.from_matrix(evecs)           # principal frame -> template frame
        rel1 = template.sphere_centers @ evecs     # member centres in the principal frame
        k = template.n_spheres
        rot_t = Rotation.from_quat(Q, scalar_first=True)
        rot_b = rot_t * qt                          # principal frame -> world
        qb = rot_b.as_quat(scalar_first=True)
        R = rot_b.as_matrix()                      # (n, 3, 3)
        bmass = m1 * S ** 3
        binert = evals[None, :] * (S ** 5)[:, None]
        # world angular momentum L = R diag(I) R^T w
        wb = np.einsum("nji,nj->ni", R, W)
        bang = np.einsum("nij,nj->ni", R, wb * binert)
        rel = (rel1[None, :, :] * S[:, None, None]).reshape(-1, 3)
        offs = np.einsum("nij,nkj->nki", R, rel.reshape(n, k, 3))
        mp = (P[:, None, :] + offs).reshape(-1, 3)
        mv = (V[:, None, :] + np.cross(W[:, None, :], offs)).reshape(-1, 3)
        mw = np.repeat(W, k, axis=0)
        mr = (template.sphere_radii[None, :] * S[:, None]).reshape(-1)
        nb0 = self.n_clumps
        body = np.repeat(np.arange(nb0, nb0 + n, dtype=np.int64), k)
        first = self.n_particles
        # a member contact damps with an equal share of the clump's mass: a clump resting on
        # k members then behaves as k spheres of those masses (a flat drop rebounds with the
        # input restitution); gravity acts on the clump, not on the members
        self._append_spheres(mat, mp, mr, mv, mw, np.repeat(bmass / k, k), body, rel)
        self._roff[first:] = offs.reshape(-1, 3)
        cat = np.concatenate
        lo = first + k * np.arange(n, dtype=np.int64)
        self._brange = cat([self._brange, np.stack([lo, lo + k], axis=1)])
        self._bpos = cat([self._bpos, P])
        self._bvel = cat([self._bvel, V])
        self._bang = cat([self._bang, bang])
        self._bquat = cat([self._bquat, qb])
        self._bqt = cat([self._bqt, np.tile(qt.as_quat(scalar_first=True), (n, 1))])
        self._bmass = cat([self._bmass, bmass])
        self._binert = cat([self._binert, binert])
        self._bforce = cat([self._bforce, np.zeros((n, 3))])
        self._btorque = cat([self._btorque, np.zeros((n, 3))])
        self._broll = cat([self._broll, np.zeros(n)])
        return np.arange(nb0, nb0 + n)

    def remove(self, spheres=None, clumps=None) -> int:
        """Take particles out of the simulation (an outlet or sink, as LAMMPS' delete_atoms
        or EDEM's particle killer): `spheres`, indices or a boolean mask of free spheres, and
        `clumps`, indices or a mask of clumps (with all their members).  Returns the number
        of spheres removed.

        The others keep their state, their contact and wall histories and their order:
        sphere and clump indices shift down past the removed ones (``sim.positions`` stays
        in insertion order of the particles left).  Bonds to a removed sphere go with it.
        Forces computed before the removal stay valid for the next half kick (velocity
        Verlet uses the forces at the time they were computed, when these were present).
        """
        n, nb = self.n_particles, self.n_clumps
        gone = np.zeros(n, bool)
        for what, sel, size in (("spheres", spheres, n), ("clumps", clumps, nb)):
            if sel is None:
                continue
            arr = np.asarray(sel)
            if arr.dtype == bool:
                if arr.shape != (size,):
                    raise DemInputError(f"remove: a {what} mask must have shape ({size},), "
                                        f"got {arr.shape}")
                idx = np.flatnonzero(arr)
            else:
                idx = arr.reshape(-1)
                if idx.size == 0:
                    continue
                if (not np.issubdtype(idx.dtype, np.integer)
                        or idx.min() < 0 or idx.max() >= size):
                    raise DemInputError(f"remove: {what} indices must be integers in "
                                        f"[0, {size - 1}]")
            if what == "spheres":
                members = idx[self._body[idx] >= 0]
                if members.size:
                    raise DemInputError(
                        f"remove: sphere {int(members[0])} is a member of clump "
                        f"{int(self._body[members[0]])}; remove the clump (clumps=...)")
                gone[idx] = True
            else:
                gone[np.isin(self._body, idx)] = True
        if not gone.any():
            return 0
        keep = ~gone
        new_index = np.cumsum(keep) - 1
        new_index[gone] = -1
        # pair list: rows of the kept spheres, entries to kept spheres; the map is monotone,
        # so rows stay sorted by j and the history rows move with their entries
        self._start, entry = _compact_rows(self._start, keep, keep[self._nbr])
        self._nbr = new_index[self._nbr[entry]].astype(np.int64)
        self._hist = self._hist[entry]
        if self._hroll.shape[0] == entry.shape[0]:
            self._hroll = self._hroll[entry]
        self._wstart, went = _compact_rows(self._wstart, keep, True)
        self._welem = self._welem[went]
        for name in _SPHERE_ARRAYS:
            setattr(self, name, getattr(self, name)[keep])
        if self._whroll.shape[0] == n:
            self._whroll = self._whroll[keep]
        # bonds with a removed end go
        if self._bd_i.size:
            bk = keep[self._bd_i] & keep[self._bd_j]
            self._bd_i = new_index[self._bd_i[bk]].astype(np.int64)
            self._bd_j = new_index[self._bd_j[bk]].astype(np.int64)
            for name in ("_bd_par", "_bd_state", "_bd_flag", "_bd_time"):
                setattr(self, name, getattr(self, name)[bk])
            self._bond_dt_cache = None
        # clumps: a clump goes with its members (members are removed whole, see above)
        body = self._body[keep]
        if nb:
            bkeep = np.zeros(nb, bool)
            bkeep[np.unique(body[body >= 0])] = True
            new_body = np.cumsum(bkeep) - 1
            self._body = np.where(body >= 0, new_body[np.maximum(body, 0)], -1).astype(np.int64)
            for name in _BODY_ARRAYS:
                setattr(self, name, getattr(self, name)[bkeep])
            rng = self._brange[bkeep]
            lo = new_index[rng[:, 0]]
            self._brange = np.stack([lo, lo + (rng[:, 1] - rng[:, 0])], axis=1).astype(np.int64)
        else:
            self._body = body
        self._checked_upto = int(keep[:self._checked_upto].sum())
        self.stats.removed += int(gone.sum())
        return int(gone.sum())

    def remove_below(self, z: float) -> int:
        """Remove the free spheres and the clumps whose centre is below height z (m), as a
        sink under a device: returns the number of spheres removed."""
        z = _finite_height(z, "remove_below: z = {!r} must be a finite height (m)")
        free = (self._body < 0) & (self._pos[:, 2] < z)
        return self.remove(spheres=free, clumps=self._bpos[:, 2] < z)

    @property
    def skin_steps(self) -> float:
        """How many steps of its speed a fast sphere's own share of the skin covers (see the
        class docstring); 0: half the skin for every sphere."""
        return self._skin_steps

    @skin_steps.setter
    def skin_steps(self, value):
        try:
            v = float(value)
        except (TypeError, ValueError):
            v = float("nan")
        if not (v >= 0 and math.isfinite(v)):
            raise DemInputError(f"skin_steps = {value!r} must be a finite number >= 0 (steps)")
        self._skin_steps = v

    def sort_spatially(self, cell: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Renumber the particles along a space-filling (Morton) curve of cells `cell` wide
        (m; default the neighbour cells, two largest radii plus the skin), so that particles
        close in space are close in memory.  The physical state is unchanged: contact and
        wall histories, bonds, forces and the neighbour list move with the particles (no
        rebuild); only the order of the summed contact forces, and so the rounding, changes.

        Clumps are sorted by their centre of mass and keep their members contiguous; free
        spheres by their centre.  Returns (sphere_order, clump_order): sphere i now is the
        sphere sphere_order[i] was, clump b the clump clump_order[b] was.  Indices held from
        before the call (``add_spheres``' and ``add_clumps``' return values) are stale after
        it.  Why: the contact loop reads the neighbours of each sphere; in insertion order
        they lie anywhere in memory, and a mixed flow loses the order a fill had, so a step
        of a mixed flow is faster after a sort (``sort_interval`` of the lab tests;
        tests/dem/test_sort.py checks that the state is unchanged).
        """
        n, nb = self.n_particles, self.n_clumps
        if n < 2:
            return np.arange(n), np.arange(nb)
        if self._checked_upto < n and self.walls:
            # the particles added since the last run get the insertion check now: it finds
            # them by index, which the sort changes
            if self._walls_dirty:
                self._build_wall_tables()
            self._check_wall_insertion(self._checked_upto)
        self._checked_upto = n
        if cell is None:
            cell = 2.0 * float(self._rad.max()) + float(self.skin or 0.5 * self._rad.min())
        if not (float(cell) > 0 and math.isfinite(float(cell))):
            raise DemInputError(f"sort_spatially: cell = {cell!r} must be a finite size > 0 (m)")
        free = np.flatnonzero(self._body < 0)
        upos = np.concatenate([self._bpos, self._pos[free]])
        c = np.floor((upos - upos.min(axis=0)) / float(cell)).astype(np.int64)
        order = np.argsort(_morton_key(np.minimum(c, (1 << 21) - 1)), kind="stable")
        first = np.concatenate([self._brange[:, 0], free]).astype(np.int64)
        size = np.concatenate([self._brange[:, 1] - self._brange[:, 0],
                               np.ones(free.size, np.int64)])
        lens = size[order]
        new_first = np.cumsum(lens) - lens
        perm = np.repeat(first[order] - new_first, lens) + np.arange(n)     # new -> old
        inv = np.empty(n, np.int64)
        inv[perm] = np.arange(n)
        # pair list: entry (i, j) becomes (inv i, inv j), stored in the row of the smaller;
        # where that swaps the pair's roles its history (i's relative to j's) changes sign
        rows = np.repeat(np.arange(n), np.diff(self._start))
        a, b = inv[rows], inv[self._nbr]
        flip = a > b
        lo, hi = np.where(flip, b, a), np.where(flip, a, b)
        eorder = np.lexsort((hi, lo))
        sign = np.where(flip, -1.0, 1.0)[:, None]
        self._hist = (self._hist * sign)[eorder]
        if self._hroll.shape[0] == self._nbr.shape[0] and self._nbr.shape[0]:
            self._hroll = (self._hroll * sign)[eorder]
        self._nbr = hi[eorder].astype(np.int64)
        self._start = np.concatenate([[0], np.cumsum(np.bincount(lo, minlength=n))]).astype(np.int64)
        # wall candidate rows move with their particles
        wcount = np.diff(self._wstart)[perm]
        wsrc = np.repeat(self._wstart[:-1][perm] - (np.cumsum(wcount) - wcount), wcount)
        self._welem = self._welem[wsrc + np.arange(wsrc.size)]
        self._wstart = np.concatenate([[0], np.cumsum(wcount)]).astype(np.int64)
        for name in _SPHERE_ARRAYS:
            setattr(self, name, getattr(self, name)[perm])
        if self._whroll.shape[0] == n:
            self._whroll = self._whroll[perm]
        if self._bd_i.size:
            self._bd_i = inv[self._bd_i]
            self._bd_j = inv[self._bd_j]
            self._bond_dt_cache = None
        border = order[order < nb]
        if nb:
            binv = np.empty(nb, np.int64)
            binv[border] = np.arange(nb)
            for name in _BODY_ARRAYS:
                setattr(self, name, getattr(self, name)[border])
            body = self._body[perm]
            self._body = np.where(body >= 0, binv[np.maximum(body, 0)], -1).astype(np.int64)
            lo_b = new_first[order < nb]
            self._brange = np.stack([lo_b, lo_b + lens[order < nb]], axis=1).astype(np.int64)
        else:
            self._body = self._body[perm]
        return perm, border

    def add_wall(self, geometry: Geometry, material, name: str | None = None) -> Wall:
        """Add a wall of `geometry` (Plane, Rectangle, Cylinder, Cone, Disk, Mesh) made of
        `material`.  Returns the wall handle (kinematics, force, torque)."""
        if not isinstance(geometry, Geometry):
            raise DemInputError(f"add_wall needs a wall geometry (dem.Plane, ...), got {type(geometry).__name__}")
        mat = self._material(material)
        name = name or f"{geometry.kind}{len(self.walls)}"
        if any(w.name == name for w in self.walls):
            raise DemInputError(f"wall {name!r} already exists")
        wall = Wall(self, len(self.walls), geometry, mat, name)
        self.walls.append(wall)
        row = np.zeros((1, _kw.WALL_STATE_WIDTH))
        row[0, _kw.WALL_ROT:_kw.WALL_ROT + 9] = np.eye(3).ravel()
        row[0, _kw.WALL_ACTIVE] = 1.0
        self._wstate = np.concatenate([self._wstate, row])
        self._wbuild = np.concatenate([self._wbuild, np.zeros((1, 4))])
        self._wforce = np.concatenate([self._wforce, np.zeros((1, 3))])
        self._wtorque = np.concatenate([self._wtorque, np.zeros((1, 3))])
        self._walls_changed()
        self._checked_upto = 0
        return wall

    def wall(self, name: str) -> Wall:
        for w in self.walls:
            if w.name == name:
                return w
        raise DemInputError(f"unknown wall {name!r}; walls: {[w.name for w in self.walls]}")

    def _walls_changed(self):
        self._walls_dirty = True
        self._forces_valid = False

    def _build_wall_tables(self):
        types, params, owner = [], [], []
        for w in self.walls:
            for t, p in w.geometry.elements():
                types.append(t)
                params.append(p)
                owner.append(w.index)
        nw = len(self.walls)
        self._etype = np.asarray(types, np.int64)
        self._eparam = np.asarray(params, float).reshape(-1, _kw.N_PARAMS)
        self._ewall = np.asarray(owner, np.int64)
        self._wmat = np.asarray([w.material.index for w in self.walls], np.int64)
        nseg = max([len(w.velocity_schedule) for w in self.walls] + [1])
        self._wvel_t = np.full((nw, nseg), np.inf)
        self._wvel_v = np.zeros((nw, nseg, 3))
        self._wnseg = np.zeros(nw, np.int64)
        for w in self.walls:
            for k, (t0, v) in enumerate(w.velocity_schedule):
                self._wvel_t[w.index, k] = t0
                self._wvel_v[w.index, k] = v
            self._wnseg[w.index] = len(w.velocity_schedule)
            self._wstate[w.index, _kw.WALL_ANCHOR:_kw.WALL_ANCHOR + 3] = w.rotation_point
        self._wremove = np.asarray([w.removal_time for w in self.walls], float)
        self._waxis = np.asarray([w.rotation_axis for w in self.walls], float).reshape(nw, 3)
        self._womega = np.asarray([w.angular_velocity for w in self.walls], float)
        self._wextent = np.asarray([w.geometry.extent() + np.linalg.norm(
            w.geometry.reference_point() - w.rotation_point) for w in self.walls], float)
        self._wstate[:, _kw.WALL_ACTIVE] = (self.time < self._wremove).astype(float)
        self._walls_dirty = False

    # ------------------------------------------------------------------ time step
    def _element_times(self):
        """(Rayleigh time (s), mass of a free sphere of its size and material (kg)) of every
        element."""
        if self.n_particles == 0:
            raise DemInputError("no particles: the Rayleigh time needs at least one sphere")
        r = self._rad
        tr = np.empty(r.shape[0])
        m_sphere = np.empty(r.shape[0])
        for m in self.materials:
            sel = self._mat == m.index
            tr[sel] = rayleigh_time(r[sel], m)
            m_sphere[sel] = m.density * (4.0 / 3.0) * math.pi * r[sel] ** 3
        return tr, m_sphere

    def rayleigh_time(self) -> float:
        """Rayleigh time (s) of the element with the smallest T_R (SPEC formula)."""
        return float(self._element_times()[0].min())

    def step_limit(self) -> float:
        """The largest time step (s) the engine accepts: MAX_RAYLEIGH_FRACTION of the
        smallest element limit.

        A free sphere's limit is its Rayleigh time (SPEC).  A clump member's contact moves
        its clump, not a sphere of the member's own mass, and a contact lasts as the square
        root of the mass it moves: the member's limit is its Rayleigh time times
        sqrt(m_c / m_s), never less than that time.  m_c = 1 / (1/M + (|d| + r)^2 / I_min)
        is a lower bound of the mass a contact on the member moves, normal or tangential (M
        and I_min the clump's mass and smallest principal moment, d the member's offset from
        the centre of mass, r its radius); m_s = m / 3.5 is the same for a free sphere of
        the member's radius and material (mass m, moment 0.4 m r^2), so that a free sphere
        gets the factor 1.  For Study B's 5-sphere seed the limit is 1.81 times the Rayleigh
        time of its smallest sphere, set by its end spheres; how well its impacts are resolved
        up to there: `benchmarks/step_fraction_impacts.py --fractions 0.8,1.2,1.6`."""
        tr, m_sphere = self._element_times()
        r = self._rad
        factor = np.ones(r.shape[0])
        member = self._body >= 0
        if member.any():
            b = self._body[member]
            arm = np.linalg.norm(self._rel[member], axis=1) + r[member]
            m_c = 1.0 / (1.0 / self._bmass[b] + arm ** 2 / self._binert[b].min(axis=1))
            factor[member] = np.maximum(np.sqrt(3.5 * m_c / m_sphere[member]), 1.0)
        return MAX_RAYLEIGH_FRACTION * float(np.min(tr * factor))

    def set_time_step(self, fraction: float | None = 0.2, bond_fraction: float = BOND_STEP_FRACTION,
                      seconds: float | None = None) -> float:
        """Set the time step, the one way to set it; returns it (s).

        By default `fraction` of the Rayleigh time of the smallest element (0 < fraction,
        the step at most :meth:`step_limit`: fraction <= 1 where that element is a free
        sphere) and, where there are intact bonds, at most `bond_fraction` (0 < bond_fraction
        <= 1) of the bond critical step (:meth:`bond_critical_time_step`).  `seconds` sets
        the step itself instead (it must still be below both limits)."""
        if seconds is not None:
            dt = _number(seconds, "time step seconds", "s")
            if not (dt > 0 and math.isfinite(dt)):
                raise DemInputError(f"time step seconds = {seconds!r} must be > 0 (s)")
            self._dt = dt
            if self.n_particles:
                self._check_time_step()
            return self._dt
        f = _number(fraction, "time step fraction", "of the Rayleigh time")
        if not (0 < f <= MAX_RAYLEIGH_FRACTION):
            tr, limit = (self.rayleigh_time(), self.step_limit()) if self.n_particles else (1, 1)
            if not (0 < f <= limit / tr):
                # the bound printed rounded down, so that a fraction typed as printed is taken
                raise DemInputError(
                    f"time step fraction {fraction!r} of the Rayleigh time of the smallest element "
                    f"must be in (0, {math.floor(limit / tr * 1000) / 1000:g}] here (the step "
                    f"limit {limit:.3g} s: Simulation.step_limit)")
        fb = _number(bond_fraction, "bond_fraction", "of the bond critical step")
        if not (0 < fb <= 1):
            raise DemInputError(f"bond_fraction {bond_fraction!r} of the bond critical step must be "
                                f"in (0, 1]")
        dt = f * self.rayleigh_time()
        tb = self.bond_critical_time_step()
        self._dt = min(dt, fb * tb)
        return self._dt

    @property
    def time_step(self) -> float | None:
        """The time step (s), None until set; set it with :meth:`set_time_step`."""
        return self._dt

    def _check_time_step(self):
        limit = self.step_limit()
        if self._dt > limit:
            raise DemInputError(
                f"time step {self._dt:.3g} s is above the stability limit {limit:.3g} s (the "
                f"Rayleigh time of the smallest element is {self.rayleigh_time():.3g} s; "
                f"Simulation.step_limit; use set_time_step(fraction=0.2), or "
                f"set_time_step(seconds=...) with at most {limit:.3g} s)")
        tb = self.bond_critical_time_step()
        if self._dt > tb:
            raise DemInputError(
                f"time step {self._dt:.3g} s is above the critical step of the bonds, {tb:.3g} s "
                f"(2 / omega_max of the bond springs; use set_time_step(), which takes at most "
                f"{BOND_STEP_FRACTION:g} of it, or set_time_step(seconds=...) with at most {tb:.3g} s)")

    # ------------------------------------------------------------------ running
    def _prepare(self):
        if self.n_particles == 0:
            raise DemInputError("no particles to simulate: add_spheres first")
        if self._dt is None:
            self.set_time_step(0.2)
        self._check_time_step()
        if self.skin is None:
            self.skin = 0.5 * float(self._rad.min())
        if self._walls_dirty:
            self._build_wall_tables()
        used = set(np.unique(self._mat).tolist())
        pairs = {(min(a, b), max(a, b)) for a in used for b in used}
        pairs |= {(min(a, w.material.index), max(a, w.material.index)) for a in used for w in self.walls}
        missing = sorted(p for p in pairs if p not in self.interactions)
        if missing:
            names = ", ".join(f"{self.materials[a].name}-{self.materials[b].name}" for a, b in missing)
            raise DemInputError(f"no interaction set for material pair(s) {names}: call set_interaction")
        model = self.contact_model
        self._table = pair_table(self.materials, self.interactions,
                                 model.rolling_lever_kind)
        if model.rolling == "constant_torque_fixed":
            unset = [f"{self.materials[a].name}-{self.materials[b].name}" for a, b in sorted(pairs)
                     if self.interactions[(a, b)].rolling_friction > 0
                     and self.interactions[(a, b)].rolling_lever == 0.0]
            if unset:
                raise DemInputError(
                    "rolling law 'constant_torque_fixed' needs rolling_lever > 0 (m) in "
                    f"set_interaction for every pair with rolling friction; not given for: "
                    + ", ".join(unset))
        if model.needs_rolling_history:
            if self._hroll.shape[0] != self._nbr.shape[0]:
                self._hroll = np.zeros((self._nbr.shape[0], 3))
            if self._whroll.shape[0] != self.n_particles:
                self._whroll = np.zeros((self.n_particles, _KW, 3))
        if self._checked_upto < self.n_particles and len(self.walls):
            self._check_wall_insertion(self._checked_upto)
        self._checked_upto = self.n_particles
        return model.kernels()

    def _check_wall_insertion(self, first: int):
        over, which = _kw.wall_overlaps(self._pos[first:], self._rad[first:], self._etype,
                                        self._eparam, self._ewall, self._wstate)
        bad = np.flatnonzero(over > 0.05 * self._rad[first:])
        if bad.size:
            i = int(bad[0])
            wall = self.walls[int(self._ewall[which[i]])]
            raise DemInputError(
                f"{bad.size} sphere(s) inserted through a wall: sphere {first + i} (radius "
                f"{self._rad[first + i]:.4g} m) overlaps wall {wall.name!r} by {over[i]:.4g} m; "
                f"place particles clear of the walls")

    def _advance(self, nsteps: int):
        import numba
        kern = self._prepare()
        nthreads = int(self.threads or numba.get_num_threads())
        if self.threads:
            numba.set_num_threads(nthreads)
        t0 = _time.perf_counter()
        need_hroll = self.contact_model.needs_rolling_history
        hroll = self._hroll if need_hroll else np.zeros((0, 3))
        whroll = self._whroll if need_hroll else np.zeros((0, _KW, 3))
        out = kern.advance(
            int(nsteps), self.time, self._dt, self._forces_valid, self.gravity, self.skin,
            self.skin_steps,
            self._pos, self._vel, self._omg, self._rad, self._mass, self._inertia, self._mat,
            self._force, self._torque, self._rollm, self._table, self._start, self._nbr,
            self._hist, hroll,
            self._pos_build, self._etype, self._eparam, self._ewall, self._wstate, self._wmat,
            self._wvel_t, self._wvel_v, self._wnseg, self._wremove, self._waxis, self._womega,
            self._wextent, self._wbuild, self._wstart, self._welem, self._wslot, self._wnslot,
            self._whist,
            whroll, self._wforce, self._wtorque, nthreads, need_hroll, self._stats,
            self._body, self._brange, self._bpos, self._bvel, self._bang, self._bquat,
            self._bmass, self._binert, self._bforce, self._btorque, self._broll, self._rel,
            self._roff,
            self._bd_i, self._bd_j, self._bd_par, self._bd_state, self._bd_flag, self._bd_time)
        self.time, self._start, self._nbr, self._hist, hroll, self._wstart, self._welem = out
        if need_hroll:
            self._hroll = hroll
        self._forces_valid = True
        self.stats.steps += int(nsteps)
        self.stats.sphere_steps += int(nsteps) * self.n_particles
        self.stats.rebuilds += int(self._stats[2])
        self.stats.bonds_broken += int(self._stats[3])
        self.stats.wall_seconds += _time.perf_counter() - t0
        if not np.all(np.isfinite(self._pos)):
            bad = int(np.flatnonzero(~np.isfinite(self._pos).all(axis=1))[0])
            raise FloatingPointError(
                f"simulation diverged at t = {self.time:.6g} s: sphere {bad} has a non-finite "
                f"position (time step too large for the stiffness, or overlapping insertion)")

    def run(self, duration: float, record: bool = True):
        """Advance by `duration` seconds (rounded to whole steps); may be called repeatedly."""
        d = float(duration)
        if not (d >= 0 and math.isfinite(d)):
            raise DemInputError(f"run duration = {duration!r} must be >= 0 (s)")
        if self._dt is None:
            self._prepare()
        self.run_steps(int(round(d / self._dt)), record=record)

    def run_steps(self, nsteps: int, record: bool = True):
        """Advance by `nsteps` steps, calling recorders at their intervals."""
        nsteps = int(nsteps)
        if nsteps < 0:
            raise DemInputError(f"nsteps = {nsteps} must be >= 0")
        done = 0
        while done < nsteps:
            chunk = nsteps - done
            if record and self.recorders:
                due = min(r[2] for r in self.recorders)
                chunk = max(1, min(chunk, int(math.ceil((due - self.time) / self._dt - 1e-6))))
            self._advance(chunk)
            done += chunk
            if record:
                for r in self.recorders:
                    if self.time >= r[2] - 0.5 * self._dt:
                        r[1](self)
                        while r[2] <= self.time + 0.5 * self._dt:
                            r[2] += r[0]

    def add_recorder(self, every: float, callback):
        """Call callback(sim) every `every` seconds of simulated time."""
        if not float(every) > 0:
            raise DemInputError(f"recorder interval {every!r} must be > 0 (s)")
        self.recorders.append([float(every), callback, self.time + float(every)])

    def record_energy(self, every: float):
        """Record time, kinetic, potential and elastic energy and contact counts into
        ``sim.history`` every `every` seconds."""
        def rec(sim):
            h = sim.history
            et, er = sim.kinetic_energy(split=True)
            for key, val in (("time", sim.time), ("kinetic_translational", et),
                             ("kinetic_rotational", er), ("potential", sim.potential_energy()),
                             ("elastic", sim.elastic_energy()), ("pair_contacts", sim.n_pair_contacts),
                             ("wall_contacts", sim.n_wall_contacts)):
                h.setdefault(key, []).append(val)
        self.add_recorder(every, rec)

    def run_until_settled(self, max_time: float, kinetic_energy: float | None = None,
                          rms_speed: float = 0.005, check_every: float | None = None,
                          min_time: float = 0.0, above: float | None = None,
                          until=None) -> bool:
        """Run until the kinetic energy (J) stays below a threshold at two checks in a row,
        or until `max_time` more seconds have passed.  The threshold is `kinetic_energy`, or
        that of every particle moving at `rms_speed` (m/s).  above (m): if given, only the
        free spheres and clumps whose centre is above this height count, in the energy and
        in the mass of the threshold (particles that left the device, falling to a catch
        floor, do not hold a run whose device has settled).  until: if given, a callable
        ``until(sim) -> bool`` asked at every check from `min_time` on; True ends the run as
        settled too (a stop on what the run measures; the callable knows that it fired).
        Returns True if settled."""
        if not float(max_time) > 0:
            raise DemInputError(f"max_time = {max_time!r} must be > 0 (s)")
        if above is not None:
            above = _finite_height(above, "above = {!r} must be a finite height (m) or None")
        self._prepare()
        check = check_every or max(50 * self._dt, 0.01)
        t_end = self.time + float(max_time)
        t_min = self.time + float(min_time)
        below = 0
        while self.time < t_end - 0.5 * self._dt:
            self.run(min(check, t_end - self.time))
            if kinetic_energy is not None:
                thr = kinetic_energy
            else:
                free, bsel = self._counted(above)
                mass = self._mass[free].sum() + self._bmass[bsel].sum()
                thr = 0.5 * mass * rms_speed ** 2
            below = below + 1 if self.kinetic_energy(above=above) < thr else 0
            if self.time >= t_min and (below >= 2 or (until is not None and until(self))):
                return True
        return False

    # ------------------------------------------------------------------ state
    @property
    def n_particles(self) -> int:
        return self._pos.shape[0]

    @property
    def positions(self) -> np.ndarray:
        return _read_only(self._pos)

    @positions.setter
    def positions(self, p):
        p = np.asarray(p, float)
        if p.shape != self._pos.shape:
            raise DemInputError(f"positions must have shape {self._pos.shape}")
        self._refuse_member_edit("positions", self._pos, p)
        self._pos[:] = p
        self._forces_valid = False

    @property
    def velocities(self) -> np.ndarray:
        return _read_only(self._vel)

    @velocities.setter
    def velocities(self, v):
        v = np.asarray(v, float)
        if v.shape != self._vel.shape:
            raise DemInputError(f"velocities must have shape {self._vel.shape}")
        self._refuse_member_edit("velocities", self._vel, v)
        self._vel[:] = v
        self._forces_valid = False

    @property
    def angular_velocities(self) -> np.ndarray:
        return _read_only(self._omg)

    @angular_velocities.setter
    def angular_velocities(self, w):
        w = np.asarray(w, float)
        if w.shape != self._omg.shape:
            raise DemInputError(f"angular_velocities must have shape {self._omg.shape}")
        self._refuse_member_edit("angular_velocities", self._omg, w)
        self._omg[:] = w
        self._forces_valid = False

    def _refuse_member_edit(self, name, old, new):
        member = self._body >= 0
        if member.any() and not np.array_equal(old[member], new[member]):
            raise DemInputError(f"{name} of clump members follow their clump: set "
                                f"clump_{name} instead")

    @property
    def radii(self) -> np.ndarray:
        return _read_only(self._rad)

    # ------------------------------------------------------------------ bonds
    def add_bond(self, i, j, normal_stiffness: float, shear_stiffness: float,
                 normal_strength: float, shear_strength: float, radius: float,
                 damping: float = 0.0):
        """Bond spheres i and j (indices, or equal-length index arrays) by parallel bonds
        (law and breakage: :mod:`dem.kernels.bonds`).

        normal_stiffness S_n, shear_stiffness S_t: stiffness per unit area, N/m^3, > 0;
        normal_strength sigma_c, shear_strength tau_c: critical tensile and shear stress,
        Pa, > 0; radius: bonded-disk radius R_B, m, > 0 (A = pi R_B^2, J = pi R_B^4 / 2);
        damping: viscous damping ratio zeta in [0, 1] of the bond springs (default 0: the
        law of SPEC, elastic).  The bond is stress-free in the present configuration.
        Returns the indices of the new bonds."""
        I = np.atleast_1d(np.asarray(i)).astype(np.int64).reshape(-1)
        J = np.atleast_1d(np.asarray(j)).astype(np.int64).reshape(-1)
        if I.shape != J.shape:
            raise DemInputError(f"add_bond: i and j must have the same length, got {I.size} and {J.size}")
        n = self.n_particles
        bad = (I < 0) | (I >= n) | (J < 0) | (J >= n) | (I == J)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise DemInputError(f"add_bond: sphere indices must be two different spheres in "
                                f"0..{n - 1}; got ({int(I[k])}, {int(J[k])})")
        same = (self._body[I] >= 0) & (self._body[I] == self._body[J])
        if same.any():
            raise DemInputError("add_bond: the spheres of one clump are already rigidly joined")
        par = _bond_parameters(normal_stiffness, shear_stiffness, normal_strength,
                               shear_strength, radius, damping)
        rows = np.tile(par, (I.size, 1))
        rows[:, _kb.BOND_DASHPOTS] = 0.0
        if par[_kb.BOND_DASHPOTS] > 0:
            rows[:, _kb.BOND_DASHPOTS:_kb.BOND_DASHPOTS + 4] = self._bond_dashpots(I, J, par)
        first = self.n_bonds_total
        cat = np.concatenate
        self._bd_i = cat([self._bd_i, I])
        self._bd_j = cat([self._bd_j, J])
        self._bd_par = cat([self._bd_par, rows])
        self._bd_state = cat([self._bd_state, np.zeros((I.size, _kb.N_BOND_STATE))])
        self._bd_flag = cat([self._bd_flag, np.zeros(I.size, np.int64)])
        self._bd_time = cat([self._bd_time, np.full(I.size, np.inf)])
        self._forces_valid = False
        return np.arange(first, first + I.size)

    def _bond_dashpots(self, I, J, par):
        """Dashpot coefficients (n, 4) c_n, c_t (N s/m), c_twist, c_bend (N m s) of bonds
        between I and J at damping ratio par[BOND_DASHPOTS]: c = 2 zeta sqrt(k mu), mu the two-body
        effective mass (normal), mass at the bond point with the spheres' rotation
        (shear: 1/mu = sum 1/m + a^2/I), or moment of inertia (twist, bending)."""
        zeta = par[_kb.BOND_DASHPOTS]
        sn, st, rb = par[_kb.BOND_SN], par[_kb.BOND_ST], par[_kb.BOND_RADIUS]
        A = math.pi * rb ** 2
        Jp = 0.5 * math.pi * rb ** 4
        mi, mj = self._mass[I], self._mass[J]
        ii, ij = self._inertia[I], self._inertia[J]
        d = np.linalg.norm(self._pos[J] - self._pos[I], axis=1)
        ri, rj = self._rad[I], self._rad[J]
        ai = d * ri / (ri + rj)
        aj = d - ai
        mu_n = 1.0 / (1.0 / mi + 1.0 / mj)
        mu_t = 1.0 / (1.0 / mi + 1.0 / mj + ai ** 2 / ii + aj ** 2 / ij)
        mu_r = 1.0 / (1.0 / ii + 1.0 / ij)
        return 2.0 * zeta * np.column_stack([np.sqrt(sn * A * mu_n), np.sqrt(st * A * mu_t),
                                             np.sqrt(st * Jp * mu_r),
                                             np.sqrt(0.5 * sn * Jp * mu_r)])

    def bond_elements_within(self, distance: float, normal_stiffness: float,
                             shear_stiffness: float, normal_strength: float,
                             shear_strength: float, radius: float, spheres=None,
                             damping: float = 0.0):
        """Bond every pair of spheres (among `spheres`, default all) whose centres are
        closer than `distance` (m) and that are not bonded yet; the other arguments as
        :meth:`add_bond`.  Returns the number of bonds formed."""
        from scipy.spatial import cKDTree

        try:
            dist = float(distance)
        except (TypeError, ValueError):
            dist = math.nan
        if not (math.isfinite(dist) and dist > 0):
            raise DemInputError(f"bond formation distance = {distance!r} must be finite and > 0 (m)")
        _bond_parameters(normal_stiffness, shear_stiffness, normal_strength, shear_strength,
                         radius, damping)
        idx = np.arange(self.n_particles) if spheres is None else np.asarray(spheres, np.int64).reshape(-1)
        if idx.size and (idx.min() < 0 or idx.max() >= self.n_particles):
            raise DemInputError(f"bond_elements_within: spheres must be indices in 0..{self.n_particles - 1}")
        if idx.size < 2:
            return 0
        pairs = cKDTree(self._pos[idx]).query_pairs(dist, output_type="ndarray")
        if pairs.size == 0:
            return 0
        I, J = idx[pairs[:, 0]], idx[pairs[:, 1]]
        I, J = np.minimum(I, J), np.maximum(I, J)
        keep = ~((self._body[I] >= 0) & (self._body[I] == self._body[J]))
        if self._bd_i.size:
            n = self.n_particles
            have = np.minimum(self._bd_i, self._bd_j) * n + np.maximum(self._bd_i, self._bd_j)
            keep &= ~np.isin(I * n + J, have)
        I, J = I[keep], J[keep]
        order = np.lexsort((J, I))
        if I.size:
            self.add_bond(I[order], J[order], normal_stiffness, shear_stiffness,
                          normal_strength, shear_strength, radius, damping)
        return int(I.size)

    @property
    def n_bonds(self) -> int:
        """Intact bonds now."""
        return int((self._bd_flag == 0).sum())

    @property
    def n_bonds_total(self) -> int:
        """Bonds ever formed (intact and broken)."""
        return int(self._bd_i.size)

    @property
    def bonds(self) -> dict:
        """All bonds as arrays: i, j, intact (bool), state (0 intact, 1 broken in tension,
        2 in shear), broken_at (s, inf if intact), normal_force (N, + tension), shear_force
        (nb, 3) N, twisting_moment (N m), bending_moment (nb, 3) N m (loads on sphere i),
        and the parameters normal_stiffness, shear_stiffness (N/m^3), normal_strength,
        shear_strength (Pa), radius (m)."""
        fn, ft, mn, mt = _bond_loads(self._bd_state)
        sn, st, sig, tau, rb = _bond_columns(self._bd_par)
        return {"i": self._bd_i.copy(), "j": self._bd_j.copy(), "intact": self._bd_flag == 0,
                "state": self._bd_flag.copy(), "broken_at": self._bd_time.copy(),
                "normal_force": fn.copy(), "shear_force": ft.copy(),
                "twisting_moment": mn.copy(), "bending_moment": mt.copy(),
                "normal_stiffness": sn.copy(), "shear_stiffness": st.copy(),
                "normal_strength": sig.copy(), "shear_strength": tau.copy(), "radius": rb.copy()}

    def bond_critical_time_step(self) -> float:
        """Estimated critical (stability) step of the intact bonds' springs, s; inf if none.

        Leapfrog integration of a spring network is stable for dt < 2 / omega_max;
        omega_max is estimated from every sphere's 6 x 6 mass-normalised stiffness block
        (normal, shear, twisting and bending springs of its bonds, k_n = S_n A, k_t = S_t A,
        k_twist = S_t J, k_bend = S_n J/2; see :func:`dem.bonded.critical_time_step`, exact
        for a bonded pair, a chain and a face-centred cubic lattice, and within 10-30 % of
        the measured limit for bonded seeds; bond damping shortens it by the factor
        sqrt(1 + zeta^2) - zeta).  The Hertz contacts beside the bonds are bounded by the
        Rayleigh time, not here: at large overlaps they can be stiffer than the Rayleigh
        time allows for (see dem.labtests.compression, which checks them as it runs)."""
        from dem.bonded import critical_time_step

        ok = self._bd_flag == 0
        nb = int(ok.sum())
        if nb == 0:
            return math.inf
        key = (self.n_bonds_total, nb, self.n_particles)
        cache = getattr(self, "_bond_dt_cache", None)
        if cache is not None and cache[0] == key:
            return cache[1]
        p = self._bd_par[ok]
        I, J = self._bd_i[ok], self._bd_j[ok]
        sn, st, _, _, rb = _bond_columns(p)
        A = math.pi * rb ** 2
        Jp = 0.5 * math.pi * rb ** 4
        # damping ratio of the dashpots (c_n = 2 zeta sqrt(k_n m*))
        m_eff = self._mass[I] * self._mass[J] / (self._mass[I] + self._mass[J])
        zeta = float((p[:, _kb.BOND_DASHPOTS] / (2.0 * np.sqrt(sn * A * m_eff))).max())
        dt = critical_time_step(self._mass, self._inertia, self._pos, self._rad, I, J,
                                sn * A, st * A, st * Jp, 0.5 * sn * Jp, damping=zeta)
        self._bond_dt_cache = (key, dt)
        return dt

    # ------------------------------------------------------------------ clumps
    @property
    def n_clumps(self) -> int:
        return self._bpos.shape[0]

    @property
    def sphere_clumps(self) -> np.ndarray:
        """The clump of each sphere (-1 for a free sphere)."""
        return _read_only(self._body)

    @property
    def clump_positions(self) -> np.ndarray:
        """Centres of mass of the clumps (n_clumps, 3), m."""
        return _read_only(self._bpos)

    @clump_positions.setter
    def clump_positions(self, p):
        self._bpos[:] = self._clump_array("clump_positions", p, 3)
        self._place_members()

    @property
    def clump_velocities(self) -> np.ndarray:
        return _read_only(self._bvel)

    @clump_velocities.setter
    def clump_velocities(self, v):
        self._bvel[:] = self._clump_array("clump_velocities", v, 3)
        self._place_members()

    @property
    def clump_orientations(self) -> np.ndarray:
        """Unit quaternions (w, x, y, z) turning each clump's template frame into the world."""
        from scipy.spatial.transform import Rotation
        if not self.n_clumps:
            return np.zeros((0, 4))
        rb = Rotation.from_quat(self._bquat, scalar_first=True)
        rt = Rotation.from_quat(self._bqt, scalar_first=True)
        q = (rb * rt.inv()).as_quat(scalar_first=True)
        return q * np.where(q[:, :1] < 0, -1.0, 1.0)

    @clump_orientations.setter
    def clump_orientations(self, q):
        from scipy.spatial.transform import Rotation
        w = self.clump_angular_velocities
        q = self._clump_array("clump_orientations", q, 4)
        if np.any(np.linalg.norm(q, axis=1) < 1e-12):
            raise DemInputError("clump_orientations must be nonzero quaternions (w, x, y, z)")
        rb = Rotation.from_quat(q, scalar_first=True) * Rotation.from_quat(self._bqt, scalar_first=True)
        self._bquat[:] = rb.as_quat(scalar_first=True)
        self._set_angular(w)

    @property
    def clump_angular_velocities(self) -> np.ndarray:
        """World-frame angular velocities of the clumps (n_clumps, 3), rad/s."""
        R = self._clump_matrices()
        Lb = np.einsum("nji,nj->ni", R, self._bang) / self._binert
        return np.einsum("nij,nj->ni", R, Lb)

    @clump_angular_velocities.setter
    def clump_angular_velocities(self, w):
        self._set_angular(self._clump_array("clump_angular_velocities", w, 3))

    @property
    def clump_angular_momenta(self) -> np.ndarray:
        """World-frame angular momenta about each clump's centre of mass, kg m^2/s."""
        return _read_only(self._bang)

    @property
    def clump_masses(self) -> np.ndarray:
        return _read_only(self._bmass)

    @property
    def clump_principal_inertia(self) -> np.ndarray:
        """Principal moments of inertia of each clump (n_clumps, 3), kg m^2."""
        return _read_only(self._binert)

    @property
    def total_mass(self) -> float:
        """Mass of all free spheres and clumps, kg."""
        return float(self._mass[self._body < 0].sum() + self._bmass.sum())

    def _clump_matrices(self):
        from scipy.spatial.transform import Rotation
        if not self.n_clumps:
            return np.zeros((0, 3, 3))
        return Rotation.from_quat(self._bquat, scalar_first=True).as_matrix()

    def _clump_array(self, name, X, width):
        X = np.asarray(X, float)
        if X.shape != (self.n_clumps, width) or not np.all(np.isfinite(X)):
            raise DemInputError(f"{name} must be finite with shape ({self.n_clumps}, {width})")
        return X

    def _set_angular(self, w):
        R = self._clump_matrices()
        wb = np.einsum("nji,nj->ni", R, w)
        self._bang[:] = np.einsum("nij,nj->ni", R, wb * self._binert)
        self._place_members()

    def _place_members(self):
        from dem.kernels.bodies import place_members
        if self.n_clumps:
            self._bquat /= np.linalg.norm(self._bquat, axis=1)[:, None]
            place_members(self._brange, self._bpos, self._bvel, self._bang, self._bquat,
                          self._binert, self._rel, self._roff, self._pos, self._vel, self._omg)
        self._forces_valid = False

    @property
    def masses(self) -> np.ndarray:
        return _read_only(self._mass)

    @property
    def forces(self) -> np.ndarray:
        """Total force on each sphere at the last step (N)."""
        return _read_only(self._force)

    @property
    def torques(self) -> np.ndarray:
        """Total torque on each sphere at the last step (N m), about its centre.  The type-A
        rolling resistance (magnitude M, applied by the integrator so that it can stop a
        rotation but never reverse it) is included as -M w / |w| with the angular velocity w
        at the end of the step, and as 0 for a sphere that does not turn."""
        tau = self._torque.copy()
        w = np.linalg.norm(self._omg, axis=1)
        turning = (w > 0) & (self._rollm > 0)
        tau[turning] -= (self._rollm[turning] / w[turning])[:, None] * self._omg[turning]
        return tau

    @property
    def material_ids(self) -> np.ndarray:
        return _read_only(self._mat)

    @property
    def n_pair_contacts(self) -> int:
        """Particle-particle contacts at the last step."""
        return int(self._stats[0])

    @property
    def n_wall_contacts(self) -> int:
        return int(self._stats[1])

    def contacts_per_particle(self) -> np.ndarray:
        """Particle-particle contacts of each sphere now (walls not counted)."""
        return _energy.contacts_per_particle(self._pos, self._rad, self._start, self._nbr)

    def coordination_number(self) -> float:
        """Mean number of particle-particle contacts per sphere (walls not counted, as
        LIGGGHTS' compute contact/atom)."""
        return float(self.contacts_per_particle().mean()) if self.n_particles else 0.0

    def _counted(self, above):
        """Masks of the free spheres and of the clumps whose centre is above `above` (m; all
        if None)."""
        free = self._body < 0
        if above is None:
            return free, np.ones(self.n_clumps, bool)
        return free & (self._pos[:, 2] > above), self._bpos[:, 2] > above

    def kinetic_energy(self, split: bool = False, above: float | None = None):
        """Kinetic energy, J (translational + rotational; a pair if split), of the free
        spheres and the clumps (only those whose centre is above `above`, m, if given)."""
        free, bsel = self._counted(above)
        if free.all():
            et, er = _energy.kinetic_energy(self._vel, self._omg, self._mass, self._inertia)
        else:
            et, er = _energy.kinetic_energy(self._vel[free], self._omg[free], self._mass[free],
                                            self._inertia[free])
        if self.n_clumps:
            from dem.kernels.bodies import body_kinetic_energy
            bt, br = body_kinetic_energy(self._bvel[bsel], self._bang[bsel], self._bquat[bsel],
                                         self._bmass[bsel], self._binert[bsel])
            et += bt
            er += br
        return (et, er) if split else et + er

    def potential_energy(self) -> float:
        """Gravitational potential energy relative to the origin, J."""
        free = self._body < 0
        return float(-(self._mass[free, None] * self._pos[free] * self.gravity).sum()
                     - (self._bmass[:, None] * self._bpos * self.gravity).sum())

    def elastic_energy(self) -> float:
        """Elastic energy stored in the contacts, J (Hertz normal + tangential spring)."""
        if self._walls_dirty:
            self._build_wall_tables()
        if not hasattr(self, "_table"):
            self._table = pair_table(self.materials, self.interactions)
        return float(_energy.hertz_elastic_energy(
            self._pos, self._rad, self._mat, self._start, self._nbr, self._hist, self._table,
            self._etype, self._eparam, self._ewall, self._wstate, self._wmat, self._wstart,
            self._welem, self._wslot, self._whist)) + self.bond_energy()

    def bond_energy(self) -> float:
        """Elastic energy stored in the intact bonds, J: F_n^2/(2 S_n A) + |F_t|^2/(2 S_t A)
        + M_n^2/(2 S_t J) + |M_t|^2/(S_n J) (the bending spring is S_n J/2)."""
        ok = self._bd_flag == 0
        if not ok.any():
            return 0.0
        sn, st, _, _, rb = _bond_columns(self._bd_par[ok])
        fn, ft, mn, mt = _bond_loads(self._bd_state[ok])
        A = math.pi * rb ** 2
        J = 0.5 * math.pi * rb ** 4
        e = (fn ** 2 / (2 * sn * A) + (ft ** 2).sum(1) / (2 * st * A)
             + mn ** 2 / (2 * st * J) + (mt ** 2).sum(1) / (sn * J))
        return float(e.sum())

    def total_energy(self) -> float:
        return self.kinetic_energy() + self.potential_energy() + self.elastic_energy()

    # ------------------------------------------------------------------ output
    def save_snapshot(self, path, group: str | None = None):
        """Append the particle state to an HDF5 file (see :mod:`dem.io`)."""
        from dem.io import write_snapshot
        return write_snapshot(self, path, group)

    def export_vtk(self, path):
        """Write the spheres as a ParaView-readable VTK PolyData file (.vtp)."""
        from dem.io import write_vtp
        return write_vtp(self, path)

    def pipeline(self) -> list[str]:
        """The ordered engines of one step, as run."""
        m = self.contact_model
        return [
            "1. integrate: half kick (v += dt/2 F/m, w += dt/2 T/I, then the type-A rolling "
            "resistance against w, at most stopping it) and drift (x += dt v)",
            "2. walls: move by their velocity schedule and rotation; remove at removal time",
            f"3. neighbours: cell-binned half Verlet list, skin {self.skin if self.skin else 'auto'} m "
            f"(a fast sphere's share: its speed x {self.skin_steps:g} steps, up to two skins), "
            "rebuilt when displacements could close the skin; contact history carried over",
            f"4. pair contacts: {m}",
            "5. per particle: gravity, wall contacts (same laws), half kick; wall loads recorded",
            "6. bonds (after the pair contacts, before step 5): parallel-bond loads "
            "accumulated incrementally, broken by the tensile or shear stress criterion",
            "7. clumps: member loads summed into each body (force, torque about the centre of "
            "mass), half kick of momentum and angular momentum, free rotation split about the "
            "principal axes, drift; members moved with their body",
        ]

    def __repr__(self):
        dt = f"{self._dt:.3g} s" if self._dt else "unset"
        lines = [f"Simulation(t = {self.time:.6g} s, {self.n_particles} spheres, "
                 f"{self.n_clumps} clumps, {len(self.walls)} walls, dt = {dt})"]
        lines += ["  " + s for s in self.pipeline()]
        return "\n".join(lines)


def _bond_columns(par):
    """The bond parameter table's columns (views): S_n, S_t (N/m^3), sigma_c, tau_c (Pa), R_B (m)."""
    return (par[:, _kb.BOND_SN], par[:, _kb.BOND_ST], par[:, _kb.BOND_SIGMA_C],
            par[:, _kb.BOND_TAU_C], par[:, _kb.BOND_RADIUS])


def _bond_loads(state):
    """The bond state table's loads (views): F_n (N), F_t (n, 3) N, M_n (N m), M_t (n, 3) N m."""
    return (state[:, _kb.BOND_FN], state[:, _kb.BOND_FT:_kb.BOND_FT + 3], state[:, _kb.BOND_MN],
            state[:, _kb.BOND_MT:_kb.BOND_MT + 3])


def _bond_parameters(normal_stiffness, shear_stiffness, normal_strength, shear_strength,
                     radius, damping=0.0) -> np.ndarray:
    """The kernel's parameter row (11,): S_n, S_t, sigma_c, tau_c, R_B, zeta, 0, 0, 0, 1/A,
    R_B/J (the dashpot coefficients of columns 5-8 are filled per bond by add_bond; see
    dem/kernels/bonds.py)."""
    vals = {"normal_stiffness": (normal_stiffness, "N/m^3"), "shear_stiffness": (shear_stiffness, "N/m^3"),
            "normal_strength": (normal_strength, "Pa"), "shear_strength": (shear_strength, "Pa"),
            "radius": (radius, "m")}
    out = []
    for name, (v, unit) in vals.items():
        try:
            x = float(v)
        except (TypeError, ValueError, OverflowError):
            raise DemInputError(f"bond {name} = {v!r} must be a number ({unit})") from None
        if not (math.isfinite(x) and x > 0):
            raise DemInputError(f"bond {name} = {v!r} must be finite and > 0 ({unit})")
        out.append(x)
    try:
        z = float(damping)
    except (TypeError, ValueError, OverflowError):
        raise DemInputError(f"bond damping = {damping!r} must be a number (damping ratio, -)") from None
    if not (math.isfinite(z) and 0.0 <= z <= 1.0):
        raise DemInputError(f"bond damping = {damping!r} must be a damping ratio in [0, 1]")
    row = np.zeros(_BOND_NPAR)
    row[_kb.BOND_SN:_kb.BOND_RADIUS + 1] = out
    row[_kb.BOND_DASHPOTS] = z
    rb = out[_kb.BOND_RADIUS]
    row[_kb.BOND_INV_AREA] = 1.0 / (math.pi * rb ** 2)
    row[_kb.BOND_R_OVER_J] = rb / (0.5 * math.pi * rb ** 4)
    return row

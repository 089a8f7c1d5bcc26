"""Output: HDF5 snapshots of the particle state, and ParaView-readable VTK files.

HDF5 layout (one file, many snapshots)::

    /snapshots/<index as 6 digits>/   attrs: time (s), n_particles, contact_model
        ids (N,) int64            insertion order
        positions (N, 3) m, orientations (N, 4) quaternion (w, x, y, z; identity for free
        spheres, the clump's for members), velocities (N, 3) m/s, angular_velocities (N, 3)
        rad/s, radii (N,) m, material_ids (N,) int64, clump (N,) int64 (-1 free sphere)
        clumps/ (if any): positions (B, 3) m (centres of mass), orientations (B, 4),
            velocities (B, 3), angular_velocities (B, 3), masses (B,) kg

VTK: XML PolyData (.vtp), one vertex per sphere with point data "radius", "velocity",
"angular_velocity", "id" and "material"; in ParaView apply the Glyph filter (sphere, scale
by "radius", factor 2) to see the spheres.  :func:`write_pvd` writes a collection that
ParaView plays as a time series.
"""
from __future__ import annotations

import base64
from pathlib import Path

import h5py
import numpy as np


def write_snapshot(sim, path, group: str | None = None) -> str:
    """Append the current state of `sim` to the HDF5 file `path`; returns the group name."""
    path = Path(path)
    with h5py.File(path, "a") as f:
        snaps = f.require_group("snapshots")
        name = group or f"{len(snaps):06d}"
        if name in snaps:
            del snaps[name]
        g = snaps.create_group(name)
        g.attrs["time"] = sim.time
        g.attrs["n_particles"] = sim.n_particles
        g.attrs["contact_model"] = str(sim.contact_model)
        n = sim.n_particles
        g.create_dataset("ids", data=np.arange(n, dtype=np.int64))
        g.create_dataset("positions", data=sim.positions)
        quat = np.zeros((n, 4))
        quat[:, 0] = 1.0
        body = sim.sphere_clumps
        if sim.n_clumps:
            cq = sim.clump_orientations
            quat[body >= 0] = cq[body[body >= 0]]
        g.create_dataset("orientations", data=quat)
        g.create_dataset("clump", data=body)
        if sim.n_clumps:
            c = g.create_group("clumps")
            c.create_dataset("positions", data=sim.clump_positions)
            c.create_dataset("orientations", data=sim.clump_orientations)
            c.create_dataset("velocities", data=sim.clump_velocities)
            c.create_dataset("angular_velocities", data=sim.clump_angular_velocities)
            c.create_dataset("masses", data=sim.clump_masses)
        g.create_dataset("velocities", data=sim.velocities)
        g.create_dataset("angular_velocities", data=sim.angular_velocities)
        g.create_dataset("radii", data=sim.radii)
        g.create_dataset("material_ids", data=sim.material_ids)
    return name


def read_snapshot(path, group: str | None = None) -> dict:
    """One snapshot (the last one if group is None) as a dict of arrays plus 'time'."""
    with h5py.File(path, "r") as f:
        snaps = f["snapshots"]
        name = group or sorted(snaps)[-1]
        g = snaps[name]
        out = {k: g[k][()] for k in g if isinstance(g[k], h5py.Dataset)}
        if "clumps" in g:
            out["clumps"] = {k: g["clumps"][k][()] for k in g["clumps"]}
        out["time"] = float(g.attrs["time"])
    return out


def _data_array(name, arr):
    arr = np.ascontiguousarray(arr)
    kind = {"f": "Float64", "i": "Int64"}[arr.dtype.kind]
    arr = arr.astype("<f8" if kind == "Float64" else "<i8")
    ncomp = 1 if arr.ndim == 1 else arr.shape[1]
    raw = arr.tobytes()
    # binary appended-free inline encoding: a UInt64 byte count, then the data, base64
    payload = base64.b64encode(np.uint64(len(raw)).tobytes() + raw).decode()
    return (f'<DataArray type="{kind}" Name="{name}" NumberOfComponents="{ncomp}" '
            f'format="binary">{payload}</DataArray>')


def write_vtp(sim_or_positions, path, radii=None, point_data: dict | None = None) -> Path:
    """Write spheres as VTK XML PolyData; from a Simulation or from positions and radii."""
    if radii is None:
        sim = sim_or_positions
        pos = sim.positions
        data = {"radius": sim.radii, "velocity": sim.velocities,
                "angular_velocity": sim.angular_velocities,
                "id": np.arange(sim.n_particles), "material": sim.material_ids}
    else:
        pos = np.asarray(sim_or_positions, float)
        data = {"radius": np.asarray(radii, float)}
    data.update(point_data or {})
    n = pos.shape[0]
    path = Path(path)
    conn = np.arange(n, dtype=np.int64)
    xml = [
        '<?xml version="1.0"?>',
        '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" header_type="UInt64">',
        "<PolyData>",
        f'<Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" NumberOfStrips="0" NumberOfPolys="0">',
        "<Points>", _data_array("Points", pos), "</Points>",
        "<Verts>", _data_array("connectivity", conn), _data_array("offsets", conn + 1), "</Verts>",
        '<PointData Scalars="radius">',
        *[_data_array(k, v) for k, v in data.items()],
        "</PointData>", "</Piece>", "</PolyData>", "</VTKFile>",
    ]
    path.write_text("\n".join(xml))
    return path


def write_pvd(path, files_and_times) -> Path:
    """A ParaView collection (.pvd) of (file, time) pairs: a time series."""
    path = Path(path)
    rows = "\n".join(f'<DataSet timestep="{t:.9g}" file="{Path(f).name}"/>' for f, t in files_and_times)
    path.write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                    f"<Collection>\n{rows}\n</Collection>\n</VTKFile>\n")
    return path

"""HDF5 snapshots round trip; VTK PolyData files read back by the real VTK library; .pvd."""
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest
import vtk                                   # a test dependency: no skip when it is missing
from vtk.util.numpy_support import vtk_to_numpy

import dem
from dem import io as dio


def small_sim(n=7):
    sim = dem.Simulation(gravity=(0.0, 0.0, -9.81))
    m = sim.add_material("soft", density=1000.0, shear_modulus=1e6, poisson=0.3)
    sim.set_interaction(m, m, restitution=0.3, friction=0.5)
    rng = np.random.default_rng(0)
    pos = dem.factory.lattice_in_box((0, 0, 0.002), (0.02, 0.02, 0.03), 0.004, n=n)
    rad = rng.uniform(1.0e-3, 1.5e-3, n)
    sim.add_spheres(m, pos, rad, velocities=rng.normal(0, 0.1, (n, 3)),
                    angular_velocities=rng.normal(0, 5.0, (n, 3)))
    sim.set_time_step(0.2)
    return sim


def test_two_snapshots_two_groups_read_back(tmp_path):
    sim = small_sim()
    h5 = tmp_path / "run.h5"
    s0 = dict(pos=sim.positions, vel=sim.velocities, omg=sim.angular_velocities, t=sim.time)
    g0 = sim.save_snapshot(h5)
    sim.run(2e-3)
    s1 = dict(pos=sim.positions, vel=sim.velocities, omg=sim.angular_velocities, t=sim.time)
    assert not np.allclose(s1["pos"], s0["pos"])        # the two states differ
    g1 = sim.save_snapshot(h5)
    assert g0 != g1
    with h5py.File(h5, "r") as f:
        assert sorted(f["snapshots"]) == sorted([g0, g1])
        assert f["snapshots"][g1].attrs["n_particles"] == sim.n_particles
    for g, s in ((g0, s0), (g1, s1)):
        snap = dio.read_snapshot(h5, g)
        np.testing.assert_array_equal(snap["positions"], s["pos"])
        np.testing.assert_array_equal(snap["velocities"], s["vel"])
        np.testing.assert_array_equal(snap["angular_velocities"], s["omg"])
        assert snap["time"] == s["t"]
        np.testing.assert_array_equal(snap["radii"], sim.radii)
        np.testing.assert_array_equal(snap["ids"], np.arange(sim.n_particles))
        q = snap["orientations"]
        assert q.shape == (sim.n_particles, 4)
        np.testing.assert_array_equal(q, np.tile([1.0, 0.0, 0.0, 0.0], (sim.n_particles, 1)))
    # no group: the last snapshot
    last = dio.read_snapshot(h5)
    np.testing.assert_array_equal(last["positions"], s1["pos"])
    assert last["time"] == pytest.approx(s1["t"]) and s1["t"] > 0


def _read_vtp(path):
    r = vtk.vtkXMLPolyDataReader()
    r.SetFileName(str(path))
    r.Update()
    out = r.GetOutput()
    assert r.GetErrorCode() == 0
    return out


def test_export_vtk_read_by_vtk(tmp_path):
    sim = small_sim(9)
    sim.run(1e-3)
    p = sim.export_vtk(tmp_path / "spheres.vtp")
    poly = _read_vtp(p)
    assert poly.GetNumberOfPoints() == sim.n_particles
    assert poly.GetNumberOfVerts() == sim.n_particles
    np.testing.assert_array_equal(vtk_to_numpy(poly.GetPoints().GetData()), sim.positions)
    pd = poly.GetPointData()
    np.testing.assert_array_equal(vtk_to_numpy(pd.GetArray("radius")), sim.radii)
    np.testing.assert_array_equal(vtk_to_numpy(pd.GetArray("velocity")), sim.velocities)
    assert vtk_to_numpy(pd.GetArray("velocity")).shape == (sim.n_particles, 3)
    np.testing.assert_array_equal(vtk_to_numpy(pd.GetArray("id")), np.arange(sim.n_particles))
    assert pd.GetScalars().GetName() == "radius"


def test_write_vtp_from_arrays_with_extra_point_data(tmp_path):
    pos = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0], [-1.5, 0.25, 1e-6]])
    rad = np.array([0.1, 0.2, 0.3])
    p = dio.write_vtp(pos, tmp_path / "a.vtp", radii=rad, point_data={"temperature": [1.0, 2.0, 3.0]})
    poly = _read_vtp(p)
    assert poly.GetNumberOfPoints() == 3
    np.testing.assert_array_equal(vtk_to_numpy(poly.GetPoints().GetData()), pos)
    np.testing.assert_array_equal(vtk_to_numpy(poly.GetPointData().GetArray("radius")), rad)
    np.testing.assert_array_equal(vtk_to_numpy(poly.GetPointData().GetArray("temperature")),
                                  [1.0, 2.0, 3.0])


def test_write_pvd_collection(tmp_path):
    files = []
    for k, t in enumerate([0.0, 0.0125, 0.025]):
        files.append((dio.write_vtp(np.zeros((1, 3)) + k, tmp_path / f"step_{k:03d}.vtp",
                                    radii=[0.001]), t))
    pvd = dio.write_pvd(tmp_path / "series.pvd", files)
    root = ET.parse(pvd).getroot()
    assert root.tag == "VTKFile" and root.get("type") == "Collection"
    ds = root.find("Collection").findall("DataSet")
    assert [float(d.get("timestep")) for d in ds] == [0.0, 0.0125, 0.025]
    assert [d.get("file") for d in ds] == ["step_000.vtp", "step_001.vtp", "step_002.vtp"]
    # each listed file, relative to the .pvd, is a readable PolyData file
    for k, d in enumerate(ds):
        poly = _read_vtp(pvd.parent / d.get("file"))
        np.testing.assert_array_equal(vtk_to_numpy(poly.GetPoints().GetData()), [[k, k, k]])

"""Wall geometry (closest points against a brute-force surface sampling), STL input/output,
and wall behaviour in running simulations (loads, kinematics, removal, rotation, insertion)."""
import math
import struct

import numpy as np
import pytest

import dem
from dem.kernels import walls as kw

RNG_SEED = 12345


# --------------------------------------------------------------------------- closest points
def _frame(n):
    """Two unit vectors completing the unit normal n to a right-handed orthonormal frame."""
    n = np.asarray(n, float) / np.linalg.norm(n)
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def _grid(a0, a1, h):
    return np.linspace(a0, a1, max(2, int(math.ceil((a1 - a0) / h)) + 1))


def _sample_revolution(base, axis, s_of_t, r_of_t, length, rmax, h):
    """Points of a surface of revolution; t in [0, 1] runs along a generator of `length`."""
    e1, e2 = _frame(axis)
    t = _grid(0.0, 1.0, h / length)
    phi = np.linspace(0, 2 * np.pi, max(8, int(2 * np.pi * rmax / h) + 1), endpoint=False)
    T, P = np.meshgrid(t, phi, indexing="ij")
    s, r = s_of_t(T), r_of_t(T)
    pts = (np.asarray(base)[None, None] + s[..., None] * np.asarray(axis)
           + r[..., None] * (np.cos(P)[..., None] * e1 + np.sin(P)[..., None] * e2))
    return pts.reshape(-1, 3)


H = 0.004   # sampling resolution (m) of the brute-force reference


def sample_surface(geo, element=0):
    """Dense samples (M, 3) of one element's surface, built from the geometry's own fields
    (not from the kernel's parameter rows), spacing about H."""
    if isinstance(geo, dem.Plane):       # infinite: a patch far larger than the test region
        e1, e2 = _frame(geo.normal)
        a = _grid(-1.6, 1.6, H)
        A, B = np.meshgrid(a, a, indexing="ij")
        return (geo.point + A[..., None] * e1 + B[..., None] * e2).reshape(-1, 3)
    if isinstance(geo, dem.Rectangle):
        A, B = np.meshgrid(_grid(-geo.length_u / 2, geo.length_u / 2, H),
                           _grid(-geo.length_v / 2, geo.length_v / 2, H), indexing="ij")
        return (geo.center + A[..., None] * geo.u + B[..., None] * geo.v).reshape(-1, 3)
    if isinstance(geo, dem.Cylinder):
        return _sample_revolution(geo.base, geo.axis, lambda t: t * geo.height,
                                  lambda t: geo.radius + 0 * t, geo.height, geo.radius, H)
    if isinstance(geo, dem.Cone):
        slant = math.hypot(geo.height, geo.radius_top - geo.radius_bottom)
        return _sample_revolution(geo.base, geo.axis, lambda t: t * geo.height,
                                  lambda t: geo.radius_bottom + t * (geo.radius_top - geo.radius_bottom),
                                  slant, max(geo.radius_top, geo.radius_bottom), H)
    if isinstance(geo, dem.Disk):
        if element == 1:   # the rim: a cylinder of the disk's radius on the normal's side
            return _sample_revolution(geo.center, geo.normal, lambda t: t * geo.rim_height,
                                      lambda t: geo.radius + 0 * t, geo.rim_height, geo.radius, H)
        e1, e2 = _frame(geo.normal)
        rho = _grid(geo.hole_radius, geo.radius, H)
        pts = []
        for r in rho:
            k = max(8, int(2 * np.pi * max(r, H) / H) + 1)
            phi = np.linspace(0, 2 * np.pi, k, endpoint=False)
            pts.append(geo.center + r * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2))
        return np.concatenate(pts)
    if isinstance(geo, dem.Mesh):
        a, b, c = geo.triangles[element]
        n = int(math.ceil(max(np.linalg.norm(b - a), np.linalg.norm(c - a),
                              np.linalg.norm(c - b)) / H))
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = i + j <= n
        u, v = i[keep] / n, j[keep] / n
        return a + u[:, None] * (b - a) + v[:, None] * (c - a)
    raise TypeError(geo)


def brute_distance(samples, p):
    d = np.linalg.norm(samples - p, axis=1)
    k = int(np.argmin(d))
    return d[k], samples[k]


def kernel(etype, params, p):
    qx, qy, qz, nx, ny, nz, dist, edge = kw.closest_point(etype, params, float(p[0]),
                                                          float(p[1]), float(p[2]))
    return np.array([qx, qy, qz]), np.array([nx, ny, nz]), dist, edge


GEOMETRIES = {
    "plane": (dem.Plane(point=(0.1, -0.2, 0.05), normal=(1.0, 2.0, 2.0)), 0, kw.PLANE),
    "rect": (dem.Rectangle(center=(0.05, 0.1, -0.05), normal=(0.0, 1.0, 1.0), u=(1.0, 0.0, 0.0),
                           length_u=0.6, length_v=0.4), 0, kw.RECT),
    "cylinder": (dem.Cylinder(radius=0.3, height=0.5, base=(0.1, 0.0, -0.2), axis=(1.0, 1.0, 0.5)),
                 0, kw.CYLINDER),
    "cone": (dem.Cone(radius_bottom=0.1, radius_top=0.4, height=0.5, base=(0.0, -0.2, -0.1),
                      axis=(0.0, 1.0, 1.0)), 0, kw.CONE),
    "disk": (dem.Disk(radius=0.4, center=(0.0, 0.1, 0.0), normal=(1.0, 0.0, 1.0), hole_radius=0.1,
                      rim_height=0.2), 0, kw.DISK),
    "disk_rim": (dem.Disk(radius=0.4, center=(0.0, 0.1, 0.0), normal=(1.0, 0.0, 1.0),
                          hole_radius=0.1, rim_height=0.2), 1, kw.CYLINDER),
    "triangle": (dem.Mesh(np.array([[[0.0, 0.0, 0.0], [0.6, 0.1, 0.2], [0.1, 0.5, -0.3]]])), 0,
                 kw.TRIANGLE),
}


def _edge_expected(name, geo, p):
    """Is the closest point clamped to an edge/rim? From the geometry's own definitions."""
    if name == "rect":
        r = p - geo.center
        return abs(r @ geo.u) > geo.length_u / 2 or abs(r @ geo.v) > geo.length_v / 2
    if name in ("cylinder", "disk_rim"):
        base, axis = (geo.base, geo.axis) if name == "cylinder" else (geo.center, geo.normal)
        h = geo.height if name == "cylinder" else geo.rim_height
        s = (p - base) @ axis
        return s < 0 or s > h
    if name == "cone":
        s = (p - geo.base) @ geo.axis
        rho = np.linalg.norm(p - geo.base - s * geo.axis)
        # projection of (s, rho) onto the generator from (0, r0) to (H, r1)
        g = np.array([geo.height, geo.radius_top - geo.radius_bottom])
        t = (np.array([s, rho - geo.radius_bottom]) @ g) / (g @ g)
        return t < 0 or t > 1
    if name == "disk":
        r = p - geo.center
        rho = np.linalg.norm(r - (r @ geo.normal) * geo.normal)
        return rho < geo.hole_radius or rho > geo.radius
    if name == "triangle":
        a, b, c = geo.triangles[0]
        # barycentric coordinates of the projection of p onto the triangle's plane
        m = np.column_stack([b - a, c - a])
        uv = np.linalg.lstsq(m, p - a, rcond=None)[0]
        return uv[0] < 0 or uv[1] < 0 or uv.sum() > 1
    return False


@pytest.mark.parametrize("name", list(GEOMETRIES))
def test_closest_point_matches_brute_force_sampling(name):
    geo, k, etype = GEOMETRIES[name]
    rows = geo.elements()
    assert rows[k][0] == etype
    params = rows[k][1]
    assert params.shape == (kw.N_PARAMS,)
    samples = sample_surface(geo, k)
    rng = np.random.default_rng(RNG_SEED)
    pts = rng.uniform(-0.8, 0.8, size=(150, 3))
    if name == "plane":
        # the plane is one-sided (signed distance); the reference covers the near side only,
        # and the sampled patch (+-1.6 m) is far wider than these points' projections
        pts = pts[:40]
        pts = pts + np.abs((pts - geo.point) @ geo.normal)[:, None] * geo.normal * 2 + 0.01 * geo.normal
    n_edge = [0, 0]
    for p in pts:
        q, n, dist, edge = kernel(etype, params, p)
        d_ref, _ = brute_distance(samples, p)
        # the nearest sample is at most about one sample spacing farther than the true
        # nearest point, and never nearer than it
        assert dist <= d_ref + 1e-9, (name, p, dist, d_ref)
        assert dist >= d_ref - H, (name, p, dist, d_ref)
        # q lies on the sampled surface, at the returned distance from p
        assert brute_distance(samples, q)[0] < H
        assert np.linalg.norm(p - q) == pytest.approx(abs(dist), rel=1e-9, abs=1e-12)
        # the normal is a unit vector from the surface point to p
        assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(n * dist, p - q, atol=1e-9)
        want_edge = bool(_edge_expected(name, geo, p))
        assert bool(edge) == want_edge, (name, p)
        n_edge[want_edge] += 1
    if name != "plane":   # the sample exercises both clamped and face regions
        assert n_edge[0] > 3 and n_edge[1] > 3, n_edge


@pytest.mark.parametrize("name", list(GEOMETRIES))
def test_the_called_closest_point_gives_the_inlined_one_s_bits(name):
    """The step and the wall list call closest_point_called (compiled once, not inlined: see
    its docstring); it must return what closest_point returns, to the bit, for points near
    and far, on faces, edges and rims."""
    geo, k, etype = GEOMETRIES[name]
    params = geo.elements()[k][1]
    pts = np.random.default_rng(RNG_SEED + 1).uniform(-0.8, 0.8, size=(200, 3))
    for p in pts:
        a = kw.closest_point(etype, params, float(p[0]), float(p[1]), float(p[2]))
        b = kw.closest_point_called(etype, params, float(p[0]), float(p[1]), float(p[2]))
        assert struct.pack("7d?", *a) == struct.pack("7d?", *b), (name, p, a, b)


@pytest.mark.parametrize("name", list(GEOMETRIES))
def test_element_box_holds_the_element(name):
    """The wall list skips a particle outside an element's bounding box (inflated by its
    radius and the skin) without computing the closest point: the box must hold every point
    of the element, so that no contact is ever skipped.  Checked on the sampled surface and
    on the closest points of random points; and the box is not the whole space (it culls)."""
    geo, k, etype = GEOMETRIES[name]
    params = geo.elements()[k][1]
    box = kw.element_boxes(np.array([etype]), params[None, :])[0]
    lo, hi = box[:3] - 1e-12, box[3:] + 1e-12
    pts = [*sample_surface(geo, k)]
    rng = np.random.default_rng(RNG_SEED)
    pts += [kernel(etype, params, p)[0] for p in rng.uniform(-1.0, 1.0, size=(300, 3))]
    P = np.array(pts)
    assert np.all(P >= lo) and np.all(P <= hi), name
    if name != "plane":
        assert np.all(np.isfinite(box)) and np.all(box[3:] - box[:3] < 2.0)


def test_plane_distance_is_signed_and_normal_fixed():
    geo = dem.Plane(point=(0.0, 0.0, 0.1), normal=(0.0, 0.0, 2.0))
    etype, params = geo.elements()[0]
    q, n, dist, edge = kernel(etype, params, np.array([0.3, -0.2, -0.15]))
    assert dist == pytest.approx(-0.25)       # behind the plane: negative (one-sided wall)
    np.testing.assert_allclose(n, [0, 0, 1])
    np.testing.assert_allclose(q, [0.3, -0.2, 0.1])
    assert not edge


def test_disk_rim_rows_and_both_faces():
    d = dem.Disk(radius=0.02, center=(0, 0, 0), rim_height=0.01)
    rows = d.elements()
    assert [t for t, _ in rows] == [kw.DISK, kw.CYLINDER]
    assert len(dem.Disk(radius=0.02).elements()) == 1
    # both faces of the flat disk: the normal points to the side the point is on
    for z in (0.003, -0.003):
        q, n, dist, edge = kernel(kw.DISK, rows[0][1], np.array([0.005, 0.0, z]))
        assert dist == pytest.approx(0.003)
        np.testing.assert_allclose(n, [0, 0, np.sign(z)])


def test_annulus_point_on_axis():
    d = dem.Disk(radius=0.02, hole_radius=0.005)
    q, n, dist, edge = kernel(kw.DISK, d.elements()[0][1], np.array([0.0, 0.0, 0.002]))
    # every point of the inner rim is at sqrt(h^2 + rin^2) (Pythagoras)
    assert dist == pytest.approx(math.hypot(0.002, 0.005))
    assert np.hypot(q[0], q[1]) == pytest.approx(0.005)


# --------------------------------------------------------------------------- STL
def _cube(a=0.01):
    v = np.array([[x, y, z] for z in (0, a) for y in (0, a) for x in (0, a)], float)
    faces = [(0, 2, 1), (1, 2, 3), (4, 5, 6), (5, 7, 6), (0, 1, 4), (1, 5, 4),
             (2, 6, 3), (3, 6, 7), (0, 4, 2), (2, 4, 6), (1, 3, 5), (3, 7, 5)]
    return v[np.array(faces)]


def _write_binary_stl(path, tris, header=b"binary cube"):
    with open(path, "wb") as f:
        f.write(header.ljust(80, b"\0"))
        f.write(struct.pack("<I", len(tris)))
        for t in tris:
            n = np.cross(t[1] - t[0], t[2] - t[0])
            n /= np.linalg.norm(n)
            f.write(struct.pack("<12fH", *n, *t.ravel(), 0))


def test_stl_ascii_and_binary_round_trip(tmp_path):
    tris = _cube(0.0125)
    a, b = tmp_path / "cube_ascii.stl", tmp_path / "cube_bin.stl"
    dem.write_stl_ascii(a, tris, name="cube")
    _write_binary_stl(b, tris)
    ta, tb = dem.read_stl(a), dem.read_stl(b)
    assert ta.shape == tb.shape == (12, 3, 3)
    np.testing.assert_allclose(ta, tris, rtol=1e-9, atol=1e-15)   # ASCII written with 10 digits
    np.testing.assert_allclose(tb, tris, rtol=1e-7, atol=1e-9)    # float32 in binary STL
    np.testing.assert_allclose(ta, tb, rtol=1e-7, atol=1e-9)
    m = dem.Mesh.from_stl(b, scale=1000.0)
    np.testing.assert_allclose(m.triangles, tris * 1000.0, rtol=1e-6)
    # outward normals of a closed cube: each points away from the centre
    c = tris.reshape(-1, 3).mean(axis=0)
    assert np.all(np.einsum("ij,ij->i", dem.Mesh(ta).normals, ta.mean(axis=1) - c) > 0)


def test_binary_stl_whose_header_starts_with_solid(tmp_path):
    """Many exporters write 'solid' into the binary header; the size decides the format."""
    tris = _cube()
    p = tmp_path / "solid_header.stl"
    _write_binary_stl(p, tris, header=b"solid exported by CAD")
    np.testing.assert_allclose(dem.read_stl(p), tris, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("content", [
    b"this is not an stl file at all " * 4,
    b"solid broken\n facet normal 0 0 1\n outer loop\n vertex 0 0 0\n vertex 1 x 0\n",
    b"solid short\n facet normal 0 0 1\n outer loop\n vertex 0 0 0\n vertex 1 0 0\n endloop\n",
])
def test_malformed_stl_names_the_file(tmp_path, content):
    p = tmp_path / "bad_part.stl"
    p.write_bytes(content)
    with pytest.raises(dem.DemInputError, match="bad_part.stl"):
        dem.read_stl(p)


def test_missing_stl_names_the_file(tmp_path):
    with pytest.raises(dem.DemInputError, match="nowhere.stl"):
        dem.read_stl(tmp_path / "nowhere.stl")


# --------------------------------------------------------------------------- simulations
R = 1.5e-3           # sphere radius (m)
G = 9.81


def make_sim(friction=0.5, **kw_sim):
    sim = dem.Simulation(gravity=(0.0, 0.0, -G), **kw_sim)
    m = sim.add_material("soft", density=1000.0, shear_modulus=1.0e6, poisson=0.3)
    sim.set_interaction(m, m, restitution=0.3, friction=friction)
    return sim, m


def weight(sim):
    return float(sim.masses.sum()) * G


def _rest_on(geometry, position=(0.0, 0.0, R), duration=0.05):
    sim, m = make_sim()
    wall = sim.add_wall(geometry, m)
    sim.add_spheres(m, position, R)
    sim.set_time_step(0.2)
    sim.run(duration)
    return sim, wall


def test_sphere_settles_on_plane_and_loads_it_with_its_weight():
    sim, wall = _rest_on(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)))
    # static equilibrium: the sphere pushes the wall down with its weight (Newton's 3rd law)
    np.testing.assert_allclose(wall.force, [0.0, 0.0, -weight(sim)], rtol=0.01, atol=0.01 * weight(sim))
    assert np.linalg.norm(sim.velocities) < 1e-4
    # resting with a small Hertz overlap: delta = (3 m g / (4 E* sqrt(R)))^(2/3) ~ 1.5 um
    z = sim.positions[0, 2]
    assert 0 < R - z < 1e-5


@pytest.mark.parametrize("geometry", [
    dem.Rectangle(center=(0, 0, 0), normal=(0, 0, 1), length_u=0.01, length_v=0.008),
    dem.Disk(radius=0.01, center=(0, 0, 0), rim_height=0.004),
], ids=["rectangle", "disk"])
def test_sphere_rests_on_finite_walls(geometry):
    sim, wall = _rest_on(geometry, position=(0.0005, -0.0003, R))
    np.testing.assert_allclose(wall.force, [0.0, 0.0, -weight(sim)], rtol=0.01, atol=0.01 * weight(sim))
    assert sim.n_wall_contacts == 1


A = 0.005
SQUARE = np.array([[[-A, -A, 0], [A, -A, 0], [A, A, 0]],
                   [[-A, -A, 0], [A, A, 0], [-A, A, 0]]])    # diagonal (-A,-A)-(A,A) shared


@pytest.mark.parametrize("xy", [
    (0.0, 0.0), (0.0003, -0.0002), (-0.0001, 0.0001), (0.0011, 0.0011),
    (0.001, 0.001)])
def test_mesh_shared_edge_counted_once(xy):
    sim, wall = _rest_on(dem.Mesh(SQUARE), position=(xy[0], xy[1], R))
    # one sphere on a flat square: the floor carries m g, not 2 m g (a contact across the
    # shared diagonal is one contact, dem.Mesh docstring)
    np.testing.assert_allclose(wall.force, [0.0, 0.0, -weight(sim)], rtol=0.01, atol=0.01 * weight(sim))
    assert sim.n_wall_contacts == 1


def test_mesh_shared_vertex_of_a_fan_counted_once():
    c = np.array([0.0, 0.0, 0.0])
    corners = np.array([[A, 0, 0], [0, A, 0], [-A, 0, 0], [0, -A, 0]])
    fan = np.array([[c, corners[k], corners[(k + 1) % 4]] for k in range(4)])
    sim, wall = _rest_on(dem.Mesh(fan), position=(0.0, 0.0, R))
    np.testing.assert_allclose(wall.force, [0.0, 0.0, -weight(sim)], rtol=0.01, atol=0.01 * weight(sim))


def test_sphere_falls_through_a_centred_hole():
    sim, wall = _rest_on(dem.Disk(radius=0.01, hole_radius=0.003), position=(0.0, 0.0, R + 1e-4),
                         duration=0.03)
    # free fall for 0.03 s: z drops by g t^2 / 2 = 4.4 mm
    assert sim.positions[0, 2] < R - 0.003


def test_spheres_stay_inside_a_cylinder_with_floor():
    sim, m = make_sim()
    Rc = 0.006
    sim.add_wall(dem.Cylinder(radius=Rc, height=0.02, base=(0, 0, 0), axis=(0, 0, 1)), m)
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m)
    P = np.array([[0.002, 0.0, 0.004], [-0.002, 0.001, 0.008], [0.0, -0.002, 0.012]])
    V = np.array([[0.3, 0.1, 0.0], [-0.2, 0.3, 0.0], [0.1, -0.3, 0.1]])   # thrown at the wall
    sim.add_spheres(m, P, R, velocities=V)
    sim.set_time_step(0.2)
    max_rho = [0.0]

    def watch(s):
        max_rho[0] = max(max_rho[0], float(np.hypot(s.positions[:, 0], s.positions[:, 1]).max()))
    sim.add_recorder(1e-3, watch)
    sim.run(0.1)
    # the centres never get farther than Rc - R from the axis (up to a Hertz overlap, < 5 % R)
    assert max_rho[0] < Rc - R + 0.05 * R
    assert max_rho[0] > Rc - R - 0.2 * R          # they did reach the wall
    assert np.all(sim.positions[:, 2] > 0.9 * R)


def test_funnel_catches_a_sphere():
    sim, m = make_sim()
    r0, r1, h = 0.001, 0.006, 0.006
    cone = sim.add_wall(dem.Cone(radius_bottom=r0, radius_top=r1, height=h), m)
    sim.add_spheres(m, [1e-4, 0.0, 0.004], R)
    sim.set_time_step(0.2)
    sim.run(0.15)
    # a sphere touching the generator rho = r0 + (r1 - r0) z / h with its centre on the axis
    # sits at z_c with (r0 + k z_c) / sqrt(1 + k^2) = R, k = (r1 - r0) / h
    k = (r1 - r0) / h
    z_c = (R * math.hypot(1.0, k) - r0) / k
    x, y, z = sim.positions[0]
    assert abs(z - z_c) < 0.05 * R
    assert math.hypot(x, y) < 0.1 * R
    # the funnel carries the weight on average: the vertical reaction is downward
    assert cone.force[2] < 0


def test_wall_velocity_schedule_two_segments():
    sim, m = make_sim()
    floor = sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m)
    v1, t1 = np.array([0.0, 0.0, 0.02]), 0.005
    v2, t2 = np.array([0.01, 0.0, 0.0]), 0.015       # slides sideways: the plane stays at z
    floor.set_velocity(v1, start=t1).set_velocity(v2, start=t2)
    with pytest.raises(dem.DemInputError):
        floor.set_velocity((0, 0, 0), start=0.01)     # segments must start later
    sim.add_spheres(m, [0.0, 0.0, R], R)
    sim.set_time_step(0.2)
    dt = sim.time_step
    sim.run(0.004)
    np.testing.assert_allclose(floor.displacement, 0.0, atol=1e-15)   # before the first segment
    sim.run(0.026)
    T = sim.time
    want = v1 * (t2 - t1) + v2 * (T - t2)      # piecewise-constant velocity integrated
    np.testing.assert_allclose(floor.displacement, want, atol=1.01 * dt * 0.02)
    # the lifted floor carried the sphere up by the z displacement (0.2 mm)
    assert sim.positions[0, 2] == pytest.approx(R + want[2], abs=0.01 * R)


def test_removed_plane_lets_the_sphere_fall():
    sim, m = make_sim()
    floor = sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m)
    floor.remove_at(0.01)
    sim.add_spheres(m, [0.0, 0.0, R], R)
    sim.set_time_step(0.2)
    sim.run(0.009)
    assert floor.active
    assert sim.positions[0, 2] == pytest.approx(R, abs=0.01 * R)
    sim.run(0.021)
    assert not floor.active
    np.testing.assert_allclose(floor.force, 0.0)
    fall = 0.5 * G * (sim.time - 0.01) ** 2        # free fall after the removal
    assert sim.positions[0, 2] == pytest.approx(R - fall, rel=0.02)


def test_rotating_floor_carries_the_sphere_and_feels_friction_torque():
    mu = 0.1
    sim, m = make_sim(friction=mu)
    floor = sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m)
    omega, x0 = 2.0, 0.005
    sim.add_spheres(m, [x0, 0.0, R], R)
    sim.set_time_step(0.2)
    sim.run(0.02)                       # settle on the still floor first
    floor.rotate(omega, axis=(0, 0, 1))
    sim.run(0.001)
    # still sliding (the slip v = omega x0 = 1 cm/s decays at 7/2 mu g, over ~3 ms):
    # Coulomb friction mu m g along +y on the sphere, so the wall feels -mu m g at x0 and a
    # torque about its axis of -x0 mu m g (opposing its rotation)
    assert floor.force[1] == pytest.approx(-mu * weight(sim), rel=0.05)
    assert floor.torque[2] == pytest.approx(-x0 * mu * weight(sim), rel=0.05)
    sim.run(0.004)
    # rolling without slip after the sudden start of a belt: angular momentum about the
    # contact point is conserved, v = 2/7 of the surface speed (solid sphere, I = 2/5 m R^2)
    assert sim.velocities[0, 1] == pytest.approx(2 / 7 * omega * x0, rel=0.1)
    sim.run(0.02)
    assert sim.positions[0, 1] > 2e-5           # carried along the direction of rotation
    assert abs(sim.positions[0, 2] - R) < 0.01 * R


def test_rotating_tilted_plane_lifts_the_sphere():
    """A floor rotating about the x axis tilts: the side at y > 0 rises by y sin(theta)."""
    sim, m = make_sim(friction=0.5)
    floor = sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m)
    floor.rotate(1.0, axis=(1, 0, 0), point=(0, 0, 0))
    y0 = 0.004
    sim.add_spheres(m, [0.0, y0, R], R)
    sim.set_time_step(0.2)
    sim.run(0.01)
    th = sim.time * 1.0
    # the sphere sits on the tilted plane: its centre is R from the plane n = (0, -sin, cos)
    n = np.array([0.0, -math.sin(th), math.cos(th)])
    assert sim.positions[0] @ n == pytest.approx(R, abs=0.01 * R)
    assert sim.positions[0, 2] > R + 0.5 * y0 * math.sin(th)


def test_insertion_through_a_wall_is_refused():
    sim, m = make_sim()
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m, name="floor")
    sim.add_spheres(m, [0.0, 0.0, 0.9 * R], R)        # 10 % overlap > 5 % allowed
    sim.set_time_step(0.2)
    with pytest.raises(dem.DemInputError, match="floor"):
        sim.run(1e-3)


def test_slight_overlap_with_a_wall_is_accepted():
    sim, m = make_sim()
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m)
    sim.add_spheres(m, [0.0, 0.0, 0.97 * R], R)       # 3 % overlap < 5 %
    sim.set_time_step(0.2)
    sim.run(1e-3)
    # later spheres are checked too
    sim.add_spheres(m, [0.01, 0.0, 0.5 * R], R)
    with pytest.raises(dem.DemInputError):
        sim.run(1e-3)

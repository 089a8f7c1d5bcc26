"""A Numba DEM engine for granular materials: Hertz-Mindlin spheres, moving walls.

The public API::

    import dem
    sim = dem.Simulation(gravity=(0.0, 0.0, -9.81))
    glass = sim.add_material("glass", density=2800.0, shear_modulus=2.0e10, poisson=0.2)
    sim.set_interaction(glass, glass, restitution=0.5, friction=0.3, rolling_friction=0.01,
                        rolling_model="constant_torque")
    sim.add_spheres(glass, positions=P, radii=R)
    wall = sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), glass)
    sim.set_time_step(fraction=0.2)
    sim.run(1e-3)

``dem`` knows nothing of designs, surrogates or study files.  SI units throughout.
"""
from dem import _numba_setup  # noqa: F401  (before any kernel module is imported)
from dem.contact_model import ContactModel
from dem.errors import DemInputError
from dem.materials import Interaction, Material, damping_ratio, rayleigh_time
from dem.simulation import Simulation
from dem.templates import SeedTemplate
from dem.walls import Cone, Cylinder, Disk, Mesh, Plane, Rectangle, Wall, read_stl, write_stl_ascii
from dem import factory
from dem.labtests.measure import measure_pile_angle, measure_pile_angle_image

__all__ = [
    "Simulation", "SeedTemplate", "ContactModel", "DemInputError", "Material", "Interaction", "damping_ratio",
    "rayleigh_time", "Plane", "Rectangle", "Cylinder", "Cone", "Disk", "Mesh", "Wall",
    "read_stl", "write_stl_ascii", "factory", "measure_pile_angle", "measure_pile_angle_image",
]

"""Shared fixtures of the DEM tests: small simulations of one or two spheres."""
import pytest

import dem


@pytest.fixture
def make_sim():
    """A simulation with one material 'm' and its self-interaction."""
    def _make(restitution=0.5, friction=0.3, rolling_friction=0.0, density=1000.0,
              shear_modulus=1.0e7, poisson=0.3, gravity=(0.0, 0.0, 0.0), model=None, **kw):
        sim = dem.Simulation(gravity=gravity, contact_model=model, **kw)
        m = sim.add_material("m", density=density, shear_modulus=shear_modulus, poisson=poisson)
        sim.set_interaction(m, m, restitution=restitution, friction=friction,
                            rolling_friction=rolling_friction)
        return sim, m
    return _make

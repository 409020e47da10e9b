"""glider_ocp: underwater-glider physics in CasADi, turned into optimal decisions.

The public API::

    from glider_ocp import load_vehicle, GliderModel, SteadyGlide
    model = GliderModel(load_vehicle("kiost_ug400"))
    glide = SteadyGlide(model).min_ballast(target_speed=1.0289)   # m/s
"""

from .errors import GliderError, InfeasibleError, InputError
from .model import GliderModel
from .steady import GlideResult, SteadyGlide
from .vehicle import Vehicle, builtin_vehicles, load_vehicle

__version__ = "0.1.0"
__all__ = ["GlideResult", "GliderError", "GliderModel", "InfeasibleError", "InputError",
           "SteadyGlide", "Vehicle", "__version__", "builtin_vehicles", "load_vehicle"]

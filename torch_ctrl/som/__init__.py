"""Self-organising map and PCA projection (thesis chapter 4).

``fit(data, rows, cols, SOMSettings(...))`` trains a population of maps; ``fit_projection`` gives
the principal-component view of sections 4.3-4.4.
"""

from torch_ctrl.som.lattice import Lattice
from torch_ctrl.som.map import SelfOrganisingMap
from torch_ctrl.som.projection import Projection, fit_projection, state_action_vectors
from torch_ctrl.som.schedules import Schedule
from torch_ctrl.som.settings import SOMSettings, fit

__all__ = ["Lattice", "Projection", "SOMSettings", "Schedule", "SelfOrganisingMap", "fit",
           "fit_projection", "state_action_vectors"]

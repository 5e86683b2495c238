"""Plant-only parameter errors: the simulated turbine differs from the model the estimators use.

``plant_error`` in the scenario holds relative errors e (range [-0.5, 0.5]); the simulator's
turbine parameter is p_nominal * (1 + e). Only :class:`~hawt_plant_sim.plant.PlantCore` (and so
:func:`hawt_controller.closed_loop.simulate`, the plant node and the stability check of the
loop that runs) uses :func:`plant_parameters`; the estimators (``hawt_fdi_kf.augmented
.pieces_for``, the IMM banks) build their model from :func:`hawt_common.config
.turbine_parameters`, the nominal ones.

Mapping of the issue's names to the thesis (section 3.2, table of section 3.4) and to
:class:`~hawt_turbine.parameters.TurbineParameters`:

* ``dCq_dtheta`` -> ``dCq_dtheta``: dCq/dtheta_p, the pitch derivative of the torque coefficient
  in (T_a)'_theta (3.21), the loop gain from pitch to rotor speed;
* ``c_t`` -> ``c_t``: tower stiffness of the 1st bending mode [N/m] in (3.23)-(3.24) (not the
  thrust coefficient, which is ``Ct``);
* ``J_r`` -> ``J_r``: rotor inertia [kg m^2] in (3.25)-(3.26);
* ``c_d`` -> ``c_d``: drive-train torsional stiffness of the 1st distortion mode [N m/rad] in
  (3.25)-(3.26) (the thesis's c_d is a stiffness; the dampings are k_t and k_d).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from hawt_turbine.parameters import TurbineParameters, turbine_parameters

# plant_error field -> TurbineParameters field
PLANT_ERROR_FIELDS = {"dCq_dtheta": "dCq_dtheta", "c_t": "c_t", "J_r": "J_r", "c_d": "c_d"}


def plant_parameters(cfg: dict[str, Any]) -> TurbineParameters:
    """The simulated plant's turbine: the scenario's, each ``plant_error`` field times (1 + e)."""
    nominal = turbine_parameters(cfg)
    errors = cfg.get("plant_error") or {}
    changes = {
        PLANT_ERROR_FIELDS[k]: getattr(nominal, PLANT_ERROR_FIELDS[k]) * (1.0 + e)
        for k, e in errors.items()
        if e != 0.0
    }
    return dataclasses.replace(nominal, **changes) if changes else nominal

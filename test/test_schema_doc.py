"""Every field of the schema says what it means (the schema reference table prints ``doc``), and
each section is declared by the package whose code reads it."""

from __future__ import annotations

from hawt_common.config import _CORE, _sections, schema
from hawt_common.fields import Field, leaves

# where each top-level section is declared (hawt.schema entry points)
OWNERS = {
    "turbine": "hawt_turbine.schema",
    "actuator": "hawt_plant_sim.schema",
    "noise": "hawt_plant_sim.schema",
    "wind": "hawt_plant_sim.schema",
    "plant_error": "hawt_plant_sim.schema",
    "faults": "hawt_plant_sim.schema",
    "plant": "hawt_plant_sim.schema",
    "controller": "hawt_controller.schema",
    "guard": "hawt_fdi_common.schema",
    "estimators": "hawt_fdi_common.registry",
    "estimator_model": "hawt_fdi_kf.model_schema",
    "supervision": "hawt_bringup.schema",
    "ros": "hawt_bringup.schema",
    "farm": "hawt_bringup.farm_config",
    "clock": "hawt_common.clock",
    "scada": "hawt_scada.schema",
}


def test_every_leaf_field_has_a_doc():
    fields = list(leaves(schema()))
    assert len(fields) > 200
    missing = [path for path, spec in fields if not spec.doc.strip()]
    assert not missing, f"fields without a doc: {missing}"


def test_every_section_has_a_doc_and_its_owner():
    from importlib.metadata import entry_points

    registered = {ep.name: ep.value.partition(":")[0] for ep in entry_points(group="hawt.schema")}
    assert registered == OWNERS
    assert all(sec.doc for sec in _sections().values())


def test_only_the_root_fields_stay_in_hawt_common_config():
    assert sorted(_CORE) == sorted(
        ["name", "duration", "sample_time", "seed", "namespace", "pacing", "pitch_timeout"]
    )
    assert all(isinstance(spec, Field) for spec in _CORE.values())

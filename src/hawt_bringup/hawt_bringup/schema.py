"""The ``supervision`` and ``ros`` sections of the schema: what the launcher does with the nodes
(:mod:`hawt_bringup.supervisor`, ``hawt launch``; docs/discovery_and_security.md); registered
in ``hawt.schema`` by this package's setup.cfg. The ``farm`` section is
:mod:`hawt_bringup.farm_config`'s."""

from __future__ import annotations

from hawt_common.fields import Field, Section, choice, number

# restart policy of the controller, injector, estimators and recorder (the plant, the clock
# master, is never restarted: its loss ends the run with a closed bag)
SUPERVISION = Section(
    {
        "restart": choice(
            "on-failure", ("on-failure", "no"), "restart a node that failed (not the plant)"
        ),
        "max_restarts": Field(
            int,
            5,
            lambda v: 0 <= v <= 1000,
            "an integer in [0, 1000]",
            doc="restarts of one node before the run fails",
        ),
        "backoff": number(
            0.25,
            lambda v: 0 < v <= 60,
            "a delay in (0, 60] s",
            doc="delay before the first restart, doubled per restart [s]",
        ),
        "backoff_max": number(
            8.0, lambda v: 0 < v <= 600, "a delay in (0, 600] s", doc="longest restart delay [s]"
        ),
        "stop_timeout": number(
            15.0,
            lambda v: 0 < v <= 600,
            "a timeout in (0, 600] s",
            doc="wall time each stage of nodes has to stop (SIGINT) before it is killed [s]",
        ),
    },
    doc="restart policy of the nodes (hawt_bringup.supervisor)",
)

ROS = Section(
    {
        "domain_id": Field(
            int,
            None,
            lambda v: 0 <= v <= 232,
            "an integer in [0, 232] or null",
            nullable=True,
            doc="ROS_DOMAIN_ID of the nodes (null: the environment's, else 0); hawt launch "
            "--domain N",
        ),
        "discovery_range": choice(
            "localhost",
            ("localhost", "subnet", "off", "system_default"),
            "ROS_AUTOMATIC_DISCOVERY_RANGE of the nodes unless set in the environment",
        ),
    },
    doc="ROS 2 domain and discovery of the nodes (hawt launch)",
)

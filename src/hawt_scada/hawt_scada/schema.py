"""The ``scada`` section of the schema: the OPC UA SCADA bridge (hawt scada, hawt launch --scada;
docs/scada.md); registered in ``hawt.schema`` by this package's setup.cfg."""

from __future__ import annotations

from hawt_common.fields import Field, Section, number

POLICIES = ("Basic256Sha256_Sign", "Basic256Sha256_SignAndEncrypt", "none")

SCADA = Section(
    {
        "enabled": Field(bool, False, doc="hawt launch --scada: start the bridge with the graph"),
        # loopback unless configured otherwise
        "endpoint": Field(
            str,
            "opc.tcp://127.0.0.1:4840/hawt",
            lambda v: v.startswith("opc.tcp://"),
            "opc.tcp://...",
            doc="OPC UA endpoint URL the bridge serves",
        ),
        "allow_anonymous": Field(bool, False, doc="accept anonymous sessions (as viewers)"),
        "users": Field(
            str,
            None,
            nullable=True,
            doc="YAML users file (name, salted hash, role); null: no user accounts",
        ),
        "security": Field(
            list,
            ["Basic256Sha256_Sign", "Basic256Sha256_SignAndEncrypt"],
            lambda v: bool(v) and all(p in POLICIES for p in v),
            f"a non-empty list of {list(POLICIES)}",
            doc="security policies the endpoint offers",
        ),
        "certificate_dir": Field(
            str,
            "~/.local/share/hawt/scada/pki",
            doc="directory of the server's certificate and private key",
        ),
        "trusted_certificates": Field(
            str,
            None,
            nullable=True,
            doc="directory of trusted client certificates: only those may open a secured "
            "session (null: any)",
        ),
        "state_file": Field(
            str,
            "~/.local/share/hawt/scada/acknowledged.json",
            nullable=True,
            doc="the operators' acknowledgements, kept across bridge restarts (null: not kept)",
        ),
        # ISA-18.2 chattering: one standing alarm until the level has been steady for window s
        "chatter_max_changes": Field(
            int,
            5,
            lambda v: 1 <= v <= 1000,
            "an integer in [1, 1000]",
            doc="more level changes than this within chatter_window (plant time) make an "
            "alarm chattering",
        ),
        "chatter_window": number(
            60.0,
            lambda v: 0 < v <= 3600,
            "a duration in (0, 3600] s",
            doc="window of the chattering count, and the steady time that ends it [s]",
        ),
        "discovery_period": number(
            1.0,
            lambda v: 0 < v <= 60,
            "a period in (0, 60] s",
            doc="period of the search for new turbines on the graph [s wall]",
        ),
    },
    doc="the OPC UA SCADA bridge (hawt_scada)",
)

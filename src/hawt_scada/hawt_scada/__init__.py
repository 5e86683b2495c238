"""OPC UA SCADA bridge: the FDI state and alarms of one turbine or a farm (issue 12)."""

"""Test isolation: every test process gets its own ROS domain, localhost-only discovery."""

from __future__ import annotations

import os

os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RCUTILS_LOGGING_SEVERITY", "ERROR")

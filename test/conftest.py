import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from helpers import claim_domain  # noqa: E402  (importable once the line above ran)

# Every test run gets a DDS domain no concurrent run holds, and discovery on loopback only, so it never
# sees another run or another machine.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_DOMAIN_ID"] = str(claim_domain())

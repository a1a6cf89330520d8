"""The suite's own machinery: a concurrent run never shares this run's DDS domain."""
from __future__ import annotations

import os
import subprocess
import sys

from helpers import ROOT


def test_a_concurrent_run_is_given_another_domain_even_when_it_asks_for_this_one():
    mine = int(os.environ["ROS_DOMAIN_ID"])
    script = ("import sys; sys.path.insert(0, 'test'); from helpers import claim_domain;"
              f"print(claim_domain(start={mine}), claim_domain(start={mine}))")
    other = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert other.returncode == 0, other.stderr
    first, second = map(int, other.stdout.split())
    # the other run starts its search at this run's domain: it must skip it, then skip its own first claim
    assert 1 <= first <= 200 and 1 <= second <= 200
    assert first != mine and second not in (mine, first)

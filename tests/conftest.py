"""Shared test configuration.

Hypothesis runs derandomised: the property tests draw the same examples on every run, so a CI
result is reproducible (a failure seen once is seen again, and a pass is not luck of the draw).
Set ``HYPOTHESIS_PROFILE=explore`` to search with fresh random examples locally.
"""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", deadline=None, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

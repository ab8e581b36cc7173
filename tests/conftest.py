"""Shared test configuration.

Under CI (the ``CI`` environment variable, set by the CI runner) hypothesis runs
derandomized: the same examples every run, so a landing never depends on a lucky draw.
Locally it keeps exploring new examples.
"""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

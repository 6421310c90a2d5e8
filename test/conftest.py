"""Test-wide settings: the hypothesis profile that bounds every property-based test.

The 'ci' profile (the default) keeps the generated budget small and the examples fixed (derandomized,
no example database) so `make test` stays inside its time budget on 2 cores and runs the same cases
every time; HYPOTHESIS_PROFILE=thorough runs 20x more random examples for a local hunt. No
deadline: a first call may compile numba kernels, and time is bounded by iteration counts in the
tests themselves, never by wall-clock.
"""

import os

from hypothesis import HealthCheck, settings

settings.register_profile('ci', max_examples=25, deadline=None, derandomize=True, database=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile('thorough', max_examples=500, deadline=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get('HYPOTHESIS_PROFILE', 'ci'))

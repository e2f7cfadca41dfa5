"""The Table I fixtures live in ``tests/actuator/zd_fixtures.py``; this keeps ``import zd_fixtures``
working from every test folder (``tests/`` is on ``sys.path``, see conftest.py)."""

from actuator.zd_fixtures import TABLE1_FN_HZ, system, table1, wing  # noqa: F401

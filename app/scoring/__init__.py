"""The scorer: pure numpy/scipy/stdlib, shared by the CLI, the worker and the tests.

Nothing here touches a database, the network or a plot; inputs are validated at the file boundary
(`formats`) and every result is an immutable value.
"""

SCORER_VERSION = "1.0.0"

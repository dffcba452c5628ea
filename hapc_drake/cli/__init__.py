"""The `hapc` command line: `main` assembles the commands each concern declares.

OpenBLAS is kept to one thread before anything imports numpy: its idle worker threads spin,
and on a two-core machine they starved the rig's 100 Hz tick for 20–35 ms now and then
(a missed deadline every 10–60 s); every computation here is small or single-threaded."""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

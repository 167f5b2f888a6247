"""The resident set of this process, for the benchmarks that report memory (voice, voice_renewal)."""

from __future__ import annotations

import resource


def rss_mb() -> float:
    """VmRSS in MB; off Linux, the peak resident set instead (`getrusage`)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

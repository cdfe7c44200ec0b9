"""Session-wide test settings."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

# The tests' own disk cache (cutctl.forces.reference_cache), not the user's (whatever
# CUTCTL_CACHE_DIR says): a fresh one per test session, shared with the command-line
# tests' child processes, removed at the end.
_CACHE = tempfile.mkdtemp(prefix="cutctl-test-cache-")
os.environ["CUTCTL_CACHE_DIR"] = _CACHE
atexit.register(shutil.rmtree, _CACHE, ignore_errors=True)

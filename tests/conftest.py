"""Session-wide test settings."""

from __future__ import annotations

import os
import tempfile

# The tests' own disk cache (cutctl.forces.reference_cache), not the user's: a fresh one
# per test session, shared with the command-line tests' child processes.
os.environ.setdefault("CUTCTL_CACHE_DIR", tempfile.mkdtemp(prefix="cutctl-test-cache-"))

"""The execution pipeline: plan -> IK -> checks -> executor -> report (``pipeline``),
its commands (``command``, ``check``, ``place``) and outputs.

This package is also the API function :func:`cutctl.api.execute`:
``cutctl.execute(traj, out="run/")`` calls it. The import system binds a subpackage to
its parent's attribute, so the top-level name ``cutctl.execute`` is this package
whatever ``cutctl/__init__`` says; calling the package calls the function (its class
is a ``ModuleType`` with ``__call__``), and ``cutctl.execute.pipeline`` keeps working.
"""

from __future__ import annotations

import sys
import types
from typing import Any


class _CallablePackage(types.ModuleType):
    """A package that, called, is :func:`cutctl.api.execute`."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        from cutctl.api import execute

        return execute(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage

"""crashfmu's errors: ``CrashfmuError`` and the two kinds of refusal under it.

Catch ``CrashfmuError`` where a message is shown to a person; ``InputError`` (also a
``ValueError``) is an input refused, ``FmuRefused`` an FMU that refused a call. They are
defined in ``crashfmu.model.errors`` so that the physics, which is bundled into the FMUs and
imports only the standard library, can raise them too.
"""

from .model.errors import CrashfmuError, FmuRefused, InputError

__all__ = ["CrashfmuError", "FmuRefused", "InputError"]

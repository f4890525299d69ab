"""crashfmu's errors: ``CrashfmuError`` and the two kinds of refusal under it.

Catch ``CrashfmuError`` where a message is shown to a person; ``InputError`` (also a
``ValueError``) is an input refused, ``FmuRefused`` an FMU that refused a call,
``BuildError`` a build (an FMU, the C run loop) that could not be made, and
``IntegrationFailed`` a reference integration that gave up. They are
defined in ``crashfmu.model.errors`` so that the physics, which is bundled into the FMUs and
imports only the standard library, can raise them too.
"""

from .model.errors import BuildError, CrashfmuError, FmuRefused, InputError, IntegrationFailed

__all__ = ["BuildError", "CrashfmuError", "FmuRefused", "InputError", "IntegrationFailed"]

"""The diagnosis's former module: its public names, now in :mod:`trms_identification.diagnosis`
(kept for scripts written against it for one release)."""

from trms_identification.diagnosis import *  # noqa: F403
from trms_identification.diagnosis import __all__  # noqa: F401

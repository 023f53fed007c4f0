"""CoReSAC: CoRe (contrastive recurrent state-space models, Srivastava et al.) as a Stable-Baselines3 algorithm,
and RADSAC, the paper's SAC+RAD baseline.

    from sb3_core import CoReSAC
    model = CoReSAC("CnnPolicy", env).learn(100_000)
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

# Public name -> module that defines it. Resolved lazily so that importing one part (e.g. the hyperparameter
# loader) does not import torch-heavy modules it does not need.
_EXPORTS = {
    "CoReSAC": "sb3_core.core_sac",
    "PAPER_EQUATIONS": "sb3_core.core_sac",
    "CoReSACPolicy": "sb3_core.policies",
    "CoReFeaturesExtractor": "sb3_core.extractor",
    "SequenceReplayBuffer": "sb3_core.buffers",
    "RADSAC": "sb3_core.rad_sac",
    "safe_custom_objects": "sb3_core.save_util",
    "TrainingDivergedError": "sb3_core.errors",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'sb3_core' has no attribute {name!r}")

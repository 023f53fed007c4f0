"""Which precision the pixel encoder trains in: ``mixed_precision="auto"`` picks bfloat16 where the hardware runs it
natively and float32 elsewhere.

bf16 autocast of the convolutions is a 2-4x win on GPUs with bf16 and on CPUs whose oneDNN kernels use AMX or
AVX-512-BF16, but on a CPU without them (AVX2 only, or AVX-512 without BF16) oneDNN emulates bf16 and the same
update is about 8x *slower*. The decision reads what torch itself reports about the device.
"""

from __future__ import annotations

import torch as th

#: Accepted values of ``CoReSAC(mixed_precision=...)``.
MIXED_PRECISION_CHOICES = ("auto", "no", "bf16")


def cpu_bf16_features() -> dict[str, bool]:
    """The CPU features torch reports that give oneDNN native bf16 kernels (``False`` where torch cannot say)."""

    def reported(name: str) -> bool:
        # Private in torch.cpu but present since 2.1; an older torch simply reports nothing.
        check = getattr(th.cpu, name, None)
        return bool(check()) if callable(check) else False

    return {"amx": reported("_is_amx_tile_supported"), "avx512_bf16": reported("_is_avx512_bf16_supported")}


def has_native_bf16(device: th.device) -> bool:
    """Whether ``device`` computes bf16 convolutions natively: a CUDA device with bf16, or a CPU with AMX or
    AVX-512-BF16."""
    if device.type == "cuda":
        return bool(th.cuda.is_bf16_supported())
    if device.type == "cpu":
        return any(cpu_bf16_features().values())
    return False


def resolve_mixed_precision(choice: str, device: th.device) -> tuple[str, str]:
    """The precision to train in (``"no"`` or ``"bf16"``) and a one-line reason for the log.

    :param choice: ``"auto"``, ``"no"`` or ``"bf16"``.
    :param device: the device the model trains on.
    """
    if choice not in MIXED_PRECISION_CHOICES:
        raise ValueError(f"mixed_precision must be one of {MIXED_PRECISION_CHOICES}, got {choice!r}")
    if choice != "auto":
        return choice, f"mixed_precision={choice!r} as requested"
    if device.type == "cpu":
        features = cpu_bf16_features()
        found = [name for name, present in features.items() if present]
        capability = th.backends.cpu.get_cpu_capability()
        if found:
            return "bf16", f"mixed_precision='auto': bf16 encoder, the CPU has native bf16 ({', '.join(found)})"
        return "no", f"mixed_precision='auto': fp32, the CPU ({capability}) has no AMX or AVX-512-BF16"
    if has_native_bf16(device):
        return "bf16", f"mixed_precision='auto': bf16 encoder, {device} supports bf16"
    return "no", f"mixed_precision='auto': fp32, {device} has no native bf16"

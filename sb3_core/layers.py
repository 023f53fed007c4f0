"""Small building blocks shared by the CoRe networks: MLPs and weight initialisation."""

from __future__ import annotations

import torch as th
from torch import nn


def mlp(
    input_dim: int,
    hidden_sizes: list[int],
    output_dim: int | None = None,
    activation: type[nn.Module] = nn.ELU,
    output_activation: type[nn.Module] | None = None,
    output_layer_norm: bool = False,
    layer_norm_affine: bool = False,
) -> nn.Sequential:
    """A fully connected network ``input -> hidden... -> output``.

    :param input_dim: input width.
    :param hidden_sizes: widths of the hidden layers, each followed by ``activation``.
    :param output_dim: width of a final linear layer; ``None`` ends after the last hidden layer.
    :param activation: activation after every hidden layer (the paper uses ELU everywhere except the CNN).
    :param output_activation: optional activation after the final layer.
    :param output_layer_norm: add a LayerNorm after the output (the paper's "layer norm" entries).
    :param layer_norm_affine: whether that LayerNorm has a learned scale and shift.
    """
    layers: list[nn.Module] = []
    width = input_dim
    for size in hidden_sizes:
        layers += [nn.Linear(width, size), activation()]
        width = size
    if output_dim is not None:
        layers.append(nn.Linear(width, output_dim))
        width = output_dim
    if output_activation is not None:
        layers.append(output_activation())
    if output_layer_norm:
        layers.append(nn.LayerNorm(width, elementwise_affine=layer_norm_affine))
    return nn.Sequential(*layers)


def orthogonal_init(module: nn.Module) -> None:
    """Initialise like the authors' code: orthogonal linear layers, delta-orthogonal convolutions, zero biases.

    Delta-orthogonal (all taps zero except an orthogonal centre tap, gain sqrt(2)) keeps ReLU CNN activations at a
    stable scale at initialisation.
    """
    if isinstance(module, nn.Linear):
        nn.init.orthogonal_(module.weight)
        if module.bias is not None:
            nn.init.zeros_(module.bias)
    elif isinstance(module, (nn.Conv2d, nn.ConvTranspose2d)):
        weight = module.weight
        with th.no_grad():
            weight.zero_()
            centre_h, centre_w = weight.shape[2] // 2, weight.shape[3] // 2
            nn.init.orthogonal_(weight[:, :, centre_h, centre_w], gain=nn.init.calculate_gain("relu"))
        if module.bias is not None:
            nn.init.zeros_(module.bias)

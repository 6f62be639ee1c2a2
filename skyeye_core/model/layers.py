"""Small building blocks shared by the SkyEye modules: conv + BN + LeakyReLU(0.01), Kaiming init.

The official code uses InPlaceABNSync (BN + LeakyReLU 0.01, a CUDA extension); here it is plain
``BatchNorm`` + ``LeakyReLU(0.01)`` so the model runs on CPU and exports to ONNX.
"""

from __future__ import annotations

from torch import nn

__all__ = ["LEAKY_SLOPE", "conv_bn_act", "conv3d_bn_act", "SeparableConv", "kaiming_init"]

LEAKY_SLOPE = 0.01


def conv_bn_act(in_ch: int, out_ch: int, kernel_size: int = 3, dilation: int = 1, stride: int = 1) -> nn.Sequential:
    """Conv2d (no bias, 'same' padding) + BatchNorm2d + LeakyReLU(0.01)."""
    pad = dilation * (kernel_size // 2)
    return nn.Sequential(
        nn.Conv2d(in_ch, out_ch, kernel_size, stride=stride, padding=pad, dilation=dilation, bias=False),
        nn.BatchNorm2d(out_ch),
        nn.LeakyReLU(LEAKY_SLOPE, inplace=True),
    )


def conv3d_bn_act(in_ch: int, out_ch: int, kernel_size: int = 3) -> nn.Sequential:
    """Conv3d (no bias, 'same' padding) + BatchNorm3d + LeakyReLU(0.01) over ``(B, C, Z, Y, X)``."""
    return nn.Sequential(
        nn.Conv3d(in_ch, out_ch, kernel_size, padding=kernel_size // 2, bias=False),
        nn.BatchNorm3d(out_ch),
        nn.LeakyReLU(LEAKY_SLOPE, inplace=True),
    )


class SeparableConv(nn.Sequential):
    """Depthwise 3x3 (dilation ``(dh, dw)``, no bias) + pointwise 1x1 (no bias) + BN + LeakyReLU.

    Shapes: ``(B, in_ch, H, W) -> (B, out_ch, H / stride, W / stride)``.
    """

    def __init__(self, in_ch: int, out_ch: int, dilation: tuple[int, int] = (1, 1), stride: int = 1) -> None:
        dh, dw = dilation
        super().__init__(
            nn.Conv2d(in_ch, in_ch, 3, stride=stride, padding=(dh, dw), dilation=(dh, dw), groups=in_ch, bias=False),
            nn.Conv2d(in_ch, out_ch, 1, bias=False),
            nn.BatchNorm2d(out_ch),
            nn.LeakyReLU(LEAKY_SLOPE, inplace=True),
        )


def kaiming_init(module: nn.Module) -> None:
    """Kaiming-He init for every conv in ``module`` (paper section 4.2); BN to (1, 0); biases 0."""
    for m in module.modules():
        if isinstance(m, (nn.Conv2d, nn.Conv3d)):
            nn.init.kaiming_normal_(m.weight, a=LEAKY_SLOPE, mode="fan_out", nonlinearity="leaky_relu")
            if m.bias is not None:
                nn.init.zeros_(m.bias)
        elif isinstance(m, (nn.BatchNorm2d, nn.BatchNorm3d)):
            nn.init.ones_(m.weight)
            nn.init.zeros_(m.bias)

"""Training of the SkyEye BEV network: stage 1 (implicit FV supervision through the warped voxel
grid) and stage 2 (explicit BEV supervision by pseudolabels or ground truth); docs/training.md."""

from .config import TrainConfig, load_train_config
from .trainer import train

__all__ = ["train", "TrainConfig", "load_train_config"]

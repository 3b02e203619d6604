"""Torch on one thread: the 2-core test machine is shared, and oversubscribed intra-op threads run ~10x slower."""

import torch

torch.set_num_threads(1)

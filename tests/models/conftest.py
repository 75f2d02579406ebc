"""Model tests run torch on one thread: the machine is shared and the suite must stay small."""

import torch

torch.set_num_threads(1)

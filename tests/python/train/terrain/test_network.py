"""train.terrain.network: the dense output is the patch classifier at every cell."""
import torch

from train.core.config import CONFIG_DIR
from train.terrain.classes import CLASSES
from train.terrain.network import TerrainNet, TerrainProbabilities
from train.terrain.patches import DENSE_PAD_PX, PATCH_PX
from train.training.task import load_task_config


def test_dense_output_is_the_patch_classifier_at_every_cell():
    torch.manual_seed(0)
    config = load_task_config(CONFIG_DIR / "terrain_skeleton.yaml")
    net = TerrainNet(config)
    for module in net.modules():             # non-trivial batch-norm statistics
        if isinstance(module, torch.nn.BatchNorm2d):
            module.running_mean.uniform_(-0.5, 0.5)
            module.running_var.uniform_(0.5, 2.0)
    net.eval()
    image = torch.rand(1, 3, 32, 32) * 255
    with torch.no_grad():
        dense = net(image)                    # (1, C, 8, 8)
        assert dense.shape == (1, len(CLASSES), 8, 8)
        # Outside the crop the dense mode sees the mean colour: pad with it to cut the patches.
        mean = net.mean.view(3, 1, 1)
        padded = mean.expand(3, 32 + 2 * DENSE_PAD_PX, 32 + 2 * DENSE_PAD_PX).clone()
        padded[:, DENSE_PAD_PX:-DENSE_PAD_PX, DENSE_PAD_PX:-DENSE_PAD_PX] = image[0]
        for a, b in [(0, 0), (3, 5), (7, 7), (2, 6)]:
            # Cell (a, b) is centred on input pixel ((b + 0.5)·4, (a + 0.5)·4): the patch
            # spans columns 4b − 12 … 4b + 15, i.e. padded columns 4b … 4b + 27.
            patch = padded[:, 4 * a:4 * a + PATCH_PX, 4 * b:4 * b + PATCH_PX].unsqueeze(0)
            single = net(patch, dense=False)[0, :, 0, 0]
            assert torch.allclose(single, dense[0, :, a, b], atol=1e-4)
        probabilities = TerrainProbabilities(net)(image)
        assert torch.allclose(probabilities.sum(1), torch.ones(1, 8, 8))

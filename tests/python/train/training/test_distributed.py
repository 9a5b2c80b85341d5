"""train.training.distributed: each rank's sampling stream (the 2-process job itself runs in
test_trainer.py under torchrun)."""
from train.training.distributed import sampling_seed


def test_each_rank_samples_its_own_stream():
    seeds = [sampling_seed(0, rank) for rank in range(4)]
    assert seeds[0] == 0 and len(set(seeds)) == 4
    assert sampling_seed(0, 1) != sampling_seed(1, 1)
    assert sampling_seed(0, 1) == sampling_seed(0, 1)

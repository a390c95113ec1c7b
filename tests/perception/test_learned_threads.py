"""The learned networks run on the torch threads they are given (process-wide, left so)."""
import subprocess
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="the learned features need the 'learned' extra (torch)")

from drake_vs.perception import learned_threads  # noqa: E402
from drake_vs.perception.learned_embedding import EncoderSpec, LearnedEmbedding, build_network  # noqa: E402
from drake_vs.perception.learned_pose import LearnedPose  # noqa: E402
from drake_vs.perception.learned_training import TrainingConfig, train  # noqa: E402

SPEC = EncoderSpec((96, 96), k=8, pool=1)


@pytest.fixture(autouse=True)
def torch_threads():
    """Torch's thread count is the process's: each test leaves it as it found it."""
    before = torch.get_num_threads()
    yield
    torch.set_num_threads(before)


def _threads_in_forward(network, seen):
    """Record torch's thread count while ``network`` runs (a forward hook)."""
    network.register_forward_hook(lambda module, args, out: seen.append(torch.get_num_threads()))


def test_the_embedding_and_the_pose_regressor_run_on_their_threads():
    region = np.random.default_rng(0).uniform(0, 255, SPEC.shape)
    f = LearnedEmbedding(build_network(SPEC, 0), SPEC, threads=1)
    seen = []
    _threads_in_forward(f.network, seen)
    torch.set_num_threads(3)                    # another count set since construction
    f.value(region)
    assert seen == [1] and torch.get_num_threads() == 1          # and left so
    torch.set_num_threads(2)
    f.jacobian(region)
    assert set(seen) == {1} and torch.get_num_threads() == 1
    spec = EncoderSpec((96, 96), k=8, pool=1, arch="relu")
    p = LearnedPose(build_network(spec, 0, in_channels=2, outputs=6), spec, region, [0.1] * 6, threads=2)
    seen = []
    _threads_in_forward(p.network, seen)
    p.estimate(region)
    assert seen == [2] and torch.get_num_threads() == 2


def test_no_thread_count_leaves_torchs_and_a_cap_bounds_it():
    region = np.random.default_rng(0).uniform(0, 255, SPEC.shape)
    f = LearnedEmbedding(build_network(SPEC, 0), SPEC)                  # threads None
    torch.set_num_threads(3)
    f.value(region)
    assert torch.get_num_threads() == 3
    g = LearnedEmbedding(build_network(SPEC, 0), SPEC, threads=4)
    with learned_threads.at_most(1):
        assert learned_threads.effective(4) == 1
        g.value(region)
        assert torch.get_num_threads() == 1
        torch.set_num_threads(3)
        f.value(region)                         # None under a cap: the cap
        assert torch.get_num_threads() == 1
    assert learned_threads.effective(4) == 4    # the cap ends with its block
    g.value(region)
    assert torch.get_num_threads() == 4


@pytest.mark.parametrize("bad", [0, 257, 1.5, True, "2"])
def test_bad_thread_counts_are_refused(bad):
    with pytest.raises(ValueError, match="threads"):
        LearnedEmbedding(build_network(SPEC, 0), SPEC, threads=bad)
    spec = EncoderSpec((96, 96), k=8, pool=1, arch="relu")
    with pytest.raises(ValueError, match="threads"):
        LearnedPose(build_network(spec, 0, in_channels=2, outputs=6), spec, np.zeros(spec.shape), [0.1] * 6,
                    threads=bad)


def test_training_runs_on_its_threads():
    assert TrainingConfig().threads == learned_threads.TRAINING_THREADS
    for bad in (0, learned_threads.MAX_THREADS + 1):
        with pytest.raises(ValueError, match=r"training: threads in \[1, 256\]"):
            TrainingConfig(threads=bad)
    rng = np.random.default_rng(0)
    images, labels = rng.uniform(0, 255, (12, *SPEC.shape)), rng.normal(size=(12, 6))
    torch.set_num_threads(3)
    train(images, labels, SPEC, TrainingConfig(epochs=1, threads=2))
    assert torch.get_num_threads() == 2


def test_inference_starts_no_inter_op_pool():
    """Why the inter-op threads are left alone: after our inference torch still lets the
    process set them (it refuses once that pool has started)."""
    code = ("import numpy as np, torch\n"
            "from drake_vs.perception.learned_embedding import EncoderSpec, LearnedEmbedding, build_network\n"
            "spec = EncoderSpec((96, 96), k=8, pool=1)\n"
            "f = LearnedEmbedding(build_network(spec, 0), spec, threads=2)\n"
            "x = np.random.default_rng(0).uniform(0, 255, spec.shape)\n"
            "f.value(x); f.jacobian(x)\n"
            "torch.set_num_interop_threads(1)\n"
            "print('ok')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr

"""A torch toolkit for continuous-density hidden Markov models (Rabiner 1989).

Batched over padded, variable-length sequences, log-space throughout, CPU or CUDA:

- `emissions`: Gaussian (diagonal / full covariance) and Gaussian-mixture state densities;
- `topology`: left-right (Bakis, with a maximum jump) and ergodic transition structures;
- `inference`: forward, backward, state posteriors, transition counts, Viterbi;
- `model`: `HMM`, with Baum-Welch training from many sequences;
- `mllr`: MLLR adaptation of the Gaussian means;
- `io`: saving and loading without pickle (safetensors + JSON);
- `runtime`: CPU thread and denormal settings (see `num_threads`).

Variance floors follow Rabiner §V-D (constraints against insufficient training data) and
HTK's HCompV rule (a fraction of each channel's global variance).
"""

from cye.recognition.hmm.batch import as_batch, pad_sequences
from cye.recognition.hmm.emissions import GaussianEmission, GaussianMixtureEmission
from cye.recognition.hmm.io import load_hmm, save_hmm
from cye.recognition.hmm.mllr import MLLRTransform
from cye.recognition.hmm.model import HMM, variance_floor
from cye.recognition.hmm.runtime import flush_denormals, num_threads
from cye.recognition.hmm.topology import Topology, ergodic, left_right, make_topology

__all__ = [
    "HMM",
    "GaussianEmission",
    "GaussianMixtureEmission",
    "MLLRTransform",
    "Topology",
    "as_batch",
    "ergodic",
    "flush_denormals",
    "left_right",
    "load_hmm",
    "make_topology",
    "num_threads",
    "pad_sequences",
    "save_hmm",
    "variance_floor",
]

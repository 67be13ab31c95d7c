"""Multi-modal recognition (Figure 1, first block): glove and speech signals -> timed symbols.

Exports the torch HMM toolkit's front end, `HMMClassifier` (one continuous-density HMM per
class, scikit-learn style); the toolkit itself is `cye.recognition.hmm`.
"""

from cye.recognition.classifier import HMMClassifier

__all__ = ["HMMClassifier"]

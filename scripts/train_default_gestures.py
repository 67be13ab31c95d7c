"""Train the agent's default gesture recogniser and write it where it ships.

    python scripts/train_default_gestures.py     # ~half a minute; writes assets/gestures/default

`cye.recognition.simulated.train_gesture_recognizer` loads the shipped model for its default
settings instead of training it on every first use. Rerun this after a change to the simulated
users, the features or the HMM training; tests/recognition/test_simulated.py fails until then.
"""

from __future__ import annotations

import sys
from pathlib import Path

from cye.recognition.simulated import DEFAULT_TRAINING, fit_default_model

OUT = Path(__file__).resolve().parents[1] / "assets" / "gestures" / "default"


def main() -> int:
    rec = fit_default_model()
    rec.save(OUT)
    seed, users, gestures, n_iter = DEFAULT_TRAINING
    print(f"wrote {OUT.relative_to(OUT.parents[2])}: seed {seed}, {users} users x {gestures} "
          f"gestures, {n_iter} Baum-Welch iterations")
    return 0


if __name__ == "__main__":
    sys.exit(main())

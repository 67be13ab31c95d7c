"""Prioritised task execution (Figure 1, third block): arbitration, preemption, programs."""

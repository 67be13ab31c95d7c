"""Intention interpretation (Figure 1, second block): symbols -> prioritised tasks; program CDHMMs."""

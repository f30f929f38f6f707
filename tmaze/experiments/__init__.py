"""The paper's experiments (heuristics, initialisation, scale), the numpy reference learner they
are checked against, the paper's published curves, and the figures drawn from records."""

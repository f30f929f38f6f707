"""The learning layer: the Learner (one run, step by step), train() and its Result, learned
policies, and the packed many-runs driver. It builds on tmaze.engine and tmaze.core."""

"""The core layer: mazes and their files, generation, metrics (BFS, paths, coverage), the
learning config and its one resolution of automatic values, file input/output, errors. It
imports nothing else of tmaze and never Taichi."""

"""Input data: mesh files, dataset adapters and their ground truth, the toy pair, mesh intake and repair."""

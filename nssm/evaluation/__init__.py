"""Map quality against ground truth: geodesic errors, bijectivity, inversions."""

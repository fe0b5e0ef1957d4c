"""Maps between the squares and the surfaces: neural surfaces, distillation of h, refinement, export."""

"""nssm: neural semantic surface maps between genus-zero triangle meshes.

Heavy dependencies (torch, the renderer, onnxruntime) are imported lazily by
the modules that need them, so ``import nssm`` and the CPU-only stages stay light.
"""

__version__ = "0.1.0"

"""Sinew from Python: real-time deformation of glTF characters.

- :class:`Model` -- a glTF file loaded once (skeleton, clips, meshes); pickles.
- :class:`Instance` -- one character: play, cross-fade, speed, ``advance(dt)``, ``pose()``.
- :func:`bake` -- a clip at many times in one call (GIL released): positions, normals and
  joint matrices as numpy arrays without copies, the same frames as ``sinew bake``.
- :func:`simulate` -- a headless crowd, the same statistics and state hash as
  ``sinew simulate --json``.
- :func:`warp_image`, :func:`bone_heat` -- MLS image warps and bone-heat skin weights.
- :mod:`sinew.distributed` -- ``bake_many`` over a process pool or a Ray cluster.
"""

from ._sinew import (
    SKIN_METHODS,
    Instance,
    Model,
    __version__,
    bake,
    bone_heat,
    simulate,
    warp_image,
)

__all__ = [
    "SKIN_METHODS",
    "Instance",
    "Model",
    "__version__",
    "bake",
    "bone_heat",
    "simulate",
    "warp_image",
]

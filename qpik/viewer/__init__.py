"""``qpik.viewer``: a live 3D view of a robot in the browser (viser; the ``view`` extra).
See :mod:`qpik.viewer.scene`."""

from qpik.viewer.scene import Viewer, visual_shapes

__all__ = ["Viewer", "visual_shapes"]

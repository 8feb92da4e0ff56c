"""gatevision: find and approach an underwater gate with a camera and motion sensors.

The open, runnable version of Zielinski & Markowska-Kaczmar, "3D robotic navigation
using a vision-based deep reinforcement learning model", Applied Soft Computing 110
(2021) 107602.

Stages (imports run one way, top to bottom):

- ``gatevision.sim``: the PyBullet pool world, gate, props, camera and water optics.
- ``gatevision.datagen``: Algorithm 1, writes YOLO-layout datasets (uses ``sim``).
- ``gatevision.tinyyolo``: the detector: model, paper loss, training, ONNX export, runtime.
- ``gatevision.features``: the controller's visual inputs (Table 6) from detector taps.
- ``gatevision.nav``: the env (registered as ``gatevision/GateNav-v0`` on import), servo,
  controller training, DAgger distillation, evaluation; SB3 only in ``nav.sb3``.
"""

__version__ = "0.1.0"

from gatevision import provenance as _provenance

_provenance.snapshot()  # the code this process starts with (provenance.code_digest)

"""gatevision: find and approach an underwater gate with a camera and motion sensors.

The open, runnable version of Zielinski & Markowska-Kaczmar, "3D robotic navigation
using a vision-based deep reinforcement learning model", Applied Soft Computing 110
(2021) 107602.

Stages (imports run one way, top to bottom):

- ``gatevision.sim``: the PyBullet pool world, gate, props, camera and water optics.
- ``gatevision.datagen``: Algorithm 1, writes YOLO-layout datasets (uses ``sim``).
"""

__version__ = "0.1.0"


def _register() -> None:
    import gymnasium

    if "gatevision/GateNav-v0" not in gymnasium.registry:
        gymnasium.register(id="gatevision/GateNav-v0", entry_point="gatevision.nav.env:GateNavEnv")


_register()

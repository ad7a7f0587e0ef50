"""xbg: eXteroceptive Behaviour Generation for humanoid human-robot interaction.

Data path (one direction, mirrored by the sub-packages):
robot logs / simulator -> ``dataset`` episodes -> ``windows`` -> ``model`` -> ``train``
-> ``runtime`` (policy runner -> safety gate -> backend) -> ``evaluate``.
Importing ``xbg`` imports nothing heavy.
"""

__version__ = "0.1.0"
__all__ = ["__version__"]

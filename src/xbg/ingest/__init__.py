"""Robot-logger ingestion: BLF ``YarpRobotLoggerDevice`` recordings -> episodes.

Data path: ``blf_reader`` (the .mat v7.3 / HDF5 channels and PNG folders) -> ``sync``
(state onto the camera clock, the current filter, gaps) -> ``convert`` (images, validation,
``EpisodeWriter``) -> ``report`` (per-episode sync report). ``blf_writer`` writes the same
layout, for tests and for the simulator's ``--format blf``.
"""

"""LeRobotDataset v3.0: export xbg episodes to it, import its datasets as episodes.

``layout`` (paths, feature keys, value names, the name mapping), ``stats`` (``meta/stats.json``),
``export`` (``xbg export lerobot``) and ``load`` (``xbg ingest --format lerobot``). Written and
read from the format's files with pyarrow and PyAV (the ``lerobot`` extra); lerobot itself is
not needed.
"""

"""Dataset converters: Aria human recordings and robot episodes into LeRobotDataset v3 in the EMMA schema.

Modules (each one job; import them directly, this package imports nothing heavy):

* :mod:`.frames`     RGB frame sources: exported ``rgb.mp4`` (PyAV) or VRS (projectaria-tools, lazily)
* :mod:`.episode`    the converted-episode container and the world-frame ``action`` rows with their flags
* :mod:`.human`      one Aria recording -> one schema episode (alignment, retargeting, waypoints, phases)
* :mod:`.aloha_hdf5` strict reader of ALOHA / Mobile ALOHA act-plus-plus HDF5 episodes
* :mod:`.robot`      robot episodes (ALOHA HDF5, ``lerobot-record`` datasets of emma/emma_sim) -> schema
* :mod:`.encoder`    per-camera video encoder threads with back-pressure and sampled image statistics
* :mod:`.writer`     schema episodes -> LeRobotDataset: parallel workers, atomic output, hub push
* :mod:`.preview`    a frame grid PNG of a converted episode, read back through LeRobot's loader
* :mod:`.cli`        the output config and run shared by ``lerobot-emma-convert-human`` / ``-robot``
* :mod:`.ego`        an Aria recording's ego camera sampled at a rate: poses, ground-projected waypoints
"""

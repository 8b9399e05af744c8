"""The paper's experiments as runnable protocols: ``lerobot-emma-experiment --experiment.type=<protocol>``.

:mod:`.configs` (protocols, scales), :mod:`.collect` (demonstrations up to a minutes budget), :mod:`.run` (every
stage of a protocol), :mod:`.report` (result files and statistics).
"""

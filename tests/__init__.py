"""The test suite, one package per area of lerobot_emma; ``conftest.py`` holds the setup they share."""

"""The Aria MPS/VRS format: readers, writers, camera models, alignment of hands to the head trajectory."""

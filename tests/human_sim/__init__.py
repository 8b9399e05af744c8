"""The simulated person: Aria recordings of scripted human demonstrations, and their ground truth."""

"""The package as a whole: installation, plugin registration, import graph, the end-to-end demo."""

"""The command layer: each module registers its `hetswarm` commands on the CLI's app (`register(app)`).

This is the top layer (docs/extending.md, "Layers"): it may import every other package, and it is
where work that spans layers is orchestrated (figures, replays and videos after a validation).
"""

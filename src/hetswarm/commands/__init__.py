"""The command layer: each module registers its `hetswarm` commands on the CLI's app (`register(app)`).

This is the top layer (docs/architecture.md): a command turns its options into the objects of the
layers below (a config, a study of hetswarm.studies) and their progress into printed lines. Work
that spans layers is a study's, not a command's, and no command module imports another.
"""

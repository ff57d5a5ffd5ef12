"""Studies: the pipelines that span layers, as library functions below the command layer.

A study is made of stages of the lower layers — evolve (hetswarm.evolve), select and validate
(hetswarm.experiments), draw and report (hetswarm.report) — so it sits above all of them and below
the commands, which only turn options into a study and its progress into printed lines
(docs/architecture.md). Each study checks every setting of every stage before its first stage
writes anything, and each stage resumes where an interrupted one stopped:

- `validation`: a validation directory's results drawn (replay, video, figures), and the `--select` pick;
- `reproduction`: one run directory, evolved, validated and reported (`hetswarm reproduce`);
- `replication`: one reproduction per evolution seed, and the findings across them (`hetswarm replicate`);
- `ablation`: one reproduction (or replication) per model variant, and their table (`hetswarm ablate`);
- `scopes`: the checksum lists of any directory a study writes (`hetswarm check`).
"""

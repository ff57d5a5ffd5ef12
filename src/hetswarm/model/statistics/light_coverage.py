"""`light-and-coverage`: two things at once, where a division of labour should pay (docs/tasks.md).

Half the fitness is the paper's light fitness (§6: the swarm's mean light / 255 over the episode),
half the coverage of the arena (the `coverage` statistic: the fraction of its 0.5 m cells visited).
One robot cannot do both: the light pays for staying at the source, coverage for leaving it. A
heterogeneous swarm under the one group-level fitness can split the work, one group gathering at
the source (high group light, low group coverage) and the other exploring (the reverse); the
paper's analysis (group order and light, the ratio table of §8.2) is how to see whether it does.
"""

from __future__ import annotations

import numpy as np

from hetswarm.model.fitness import EpisodeMeans, fitness
from hetswarm.model.metrics import G_MAX
from hetswarm.model.statistics.coverage import NAME as COVERAGE


@fitness("light-and-coverage", "½ the paper's light fitness + ½ the fraction of the arena's cells visited", (COVERAGE,))
def light_and_coverage(m: EpisodeMeans) -> tuple[np.ndarray, np.ndarray]:
    swarm, groups = m.statistics[COVERAGE]
    return 0.5 * m.light / G_MAX + 0.5 * swarm, 0.5 * m.group_light / G_MAX + 0.5 * groups

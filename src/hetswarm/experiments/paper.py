"""The paper's reported numbers (SPEC §10), to print beside ours — never used to compute ours."""

RETEST_FITNESS = 0.38
FIRST_GENERATION_BEST = 0.3
RISE_GENERATION, PLATEAU_GENERATION = 20, 50  # Figure 5: the best rises fast around 20, plateaus near 50
RATIO_COUNTS = ("20:0", "15:5", "10:10", "5:15", "0:20")
RATIOS = {  # r_dist → mean fitness per ratio, N = 60 each
    0.0: (0.79, 0.78, 0.77, 0.73, 0.69),
    0.25: (0.76, 0.76, 0.75, 0.72, 0.68),
    0.5: (0.70, 0.71, 0.70, 0.66, 0.64),
    0.75: (0.56, 0.60, 0.60, 0.57, 0.52),
    1.0: (0.33, 0.41, 0.43, 0.43, 0.38),
    1.25: (0.06, 0.08, 0.13, 0.09, 0.12),
}
RATIO_BEST = {0.0: "20:0", 0.25: "20:0", 0.5: "15:5", 0.75: "10:10", 1.0: "10:10", 1.25: "10:10"}  # bold in Table 3
REGULATOR_P_GREEN = (1.0, 0.75, 0.75, 0.5, 0.5)
# (mean, sd) of the best (fixed 1:1) controller and of the adaptive one; paper's significance
SCALABILITY = {
    10: ((0.35, 0.10), (0.40, 0.12), "p ≤ 0.05"),
    20: ((0.39, 0.12), (0.43, 0.077), "p ≤ 0.01"),
    50: ((0.47, 0.03), (0.49, 0.03), "p ≤ 0.001"),
}
ROBUSTNESS = {
    "bimodal": ((0.43, 0.17), (0.47, 0.19), "ns"),
    "linear": ((0.51, 0.19), (0.59, 0.25), "ns"),
    "banana": ((0.25, 0.29), (0.31, 0.35), "ns"),
}
AGGREGATE = ((0.40, 0.18), (0.45, 0.22), "p ≤ 0.01/6")

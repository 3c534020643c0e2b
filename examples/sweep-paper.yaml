# An even comparison: every law on the paper's two shapes,
# 1000 random starts each in [0, 10]^2, lambda = 0.01, 3000 steps, fixed step.
# Run with:  newtonform sweep --config examples/sweep-paper.yaml --results results/sweep-paper
methods: [newton-pairwise, newton-single, gradient-squared, gradient-distance, consensus]
weighting: [error, inverse, sum]
formations: [paper-triangle, paper-parallelogram]
step_sizes: [0.01]
boxes: [10.0]
step_rule: fixed
trials: 1000
n_steps: 3000
tolerance: 0.05
seed: 1

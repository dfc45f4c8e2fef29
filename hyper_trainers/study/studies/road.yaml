# The paper's study on the bundled `road` scenario (docs/results.md): hyper-train study road
# [--quick]. On `road`, random controllers reach 0.83, so this study cannot test the paper's
# question; `hyper-train study paper` runs the same settings on the paper's task.
#
# HyperGP (mutation only; recombination 0.75 / mutation 0.25) for 50 generations and HyperNEAT
# (Table 1) for 300, 10 seeds each, as in the paper; the direct encoding (cmaes) and PPO at the
# HyperGP runs' env-step budget, 4 950 000 steps = (50 + 49 × 100 evaluations) × 1 000 steps;
# the same three algorithms trained at a 7 × 15 sensor grid; and the resolution experiment.
name: road
env: ViVAE-Road-v0
seeds: 10
target: 0.83
milestones: [0.9]   # about where "follows the road" starts in our simulator (docs/hypergp.md)
compare_at: 4950000   # every setting at HyperGP's budget, HyperNEAT's 300 generations included
# the pairs docs/results.md compares, each tested in the report (a run never reaching a level
# ranks last); not part of the study's identity, so adding a pair only rewrites the report
compare:
  - [hypergp-mutation, hyperneat]           # the paper's headline
  - [hypergp-mutation, hypergp-crossover]   # mutation only against crossover
  - [hyperneat, cmaes]                      # the direct-encoding baseline
  - [hypergp-mutation, cmaes]
  - [cmaes, ppo]                            # the two baselines
  - [hypergp-mutation, hypergp-mutation-7x15]   # trained at 3 × 5 against at 7 × 15
  - [hyperneat, hyperneat-7x15]
  - [cmaes, cmaes-7x15]
quick: {seeds: 3}
description: >
  The paper's three settings on ViVAE-Road-v0 with 10 seeds each, the direct-encoding and PPO
  baselines at HyperGP's env-step budget, the same algorithms trained from scratch at a 7 × 15
  sensor grid, and the 3 × 5 genotypes evaluated unchanged at finer grids.
settings:
  - name: hypergp-mutation
    label: HyperGP, mutation only
    algorithm: {name: hypergp, mutation_probability: 1.0, recombination_probability: 0.0}
    generations: 50
    paper: {median_generation: 20, reached: "10/10, inferred", mean_final: 0.875}   # the paper states no reach count: inferred from its figures
    quick: {generations: 10}
  - name: hypergp-crossover
    label: HyperGP, crossover 0.75 / mutation 0.25
    algorithm: {name: hypergp, mutation_probability: 0.25, recombination_probability: 0.75}
    generations: 50
    paper: {median_generation: slower, reached: 7/10, mean_final: 0.82}
    quick: {generations: 10}
  - name: hyperneat
    label: HyperNEAT (Table 1)
    algorithm: {name: hyperneat}
    generations: 300
    paper: {median_generation: 92}
    quick: {generations: 30}
  - name: cmaes
    label: CMA-ES, direct encoding
    algorithm: {name: cmaes}
    env_steps: 4950000
    quick: {env_steps: 950000}
  - name: ppo
    label: PPO (SB3, 16 envs)
    # 16 envs × 128 steps = SB3's 2 048 steps per update; minibatch 256 instead of 64: 4× the
    # steps/s (docs/ppo.md). 3 seeds: a 4.95 M-step run takes ~20 min on one core.
    algorithm: {name: ppo, n_envs: 16, n_steps: 128, batch_size: 256, eval_every: 50000}
    env_steps: 4950000
    seeds: 3
    quick: {env_steps: 50000}
  - name: hypergp-mutation-7x15
    label: HyperGP, mutation only, 7 × 15 sensors
    algorithm: {name: hypergp, mutation_probability: 1.0, recombination_probability: 0.0}
    env_kwargs: {sensor_grid: [7, 15]}
    generations: 50
    seeds: 5
    quick: {generations: 10, seeds: 2}
  - name: hyperneat-7x15
    label: HyperNEAT, 7 × 15 sensors
    algorithm: {name: hyperneat}
    env_kwargs: {sensor_grid: [7, 15]}
    generations: 300
    seeds: 5
    quick: {generations: 30, seeds: 2}
  - name: cmaes-7x15
    label: CMA-ES, 7 × 15 sensors
    algorithm: {name: cmaes}
    env_kwargs: {sensor_grid: [7, 15]}
    env_steps: 4950000
    seeds: 5
    quick: {env_steps: 950000, seeds: 2}
transfer:
  settings: [hypergp-mutation, hypergp-crossover, hyperneat]
  grids: [[3, 5], [5, 9], [7, 15], [11, 21]]
  trained: [hypergp-mutation-7x15, hyperneat-7x15, cmaes-7x15]
  direct: cmaes

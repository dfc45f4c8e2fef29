# The paper's study on the paper's task (docs/results.md): hyper-train study paper [--quick]
#
# The task was chosen by benchmarks/paper_calibration.py from what the paper says about it and
# its initial population (docs/results.md, "The paper's task"): the `paper` scenario (the
# original's arena2), 2000 steps per episode, fitness as a fraction of the cruising speed on road.
# HyperGP (mutation only; recombination 0.75 / mutation 0.25) for 50 generations and HyperNEAT
# (Table 1, and with a dynamic compatibility threshold) for 300, as in the paper: the head-to-head
# (HyperGP mutation only against HyperNEAT) with 30 seeds, the rest with 10 (issue 20); random
# search from HyperGP's and from HyperNEAT's initializer at HyperGP's env-step budget; the details
# the paper leaves unstated varied (HyperGP's offspring and population, its outputs squashed, a
# HyperNEAT population with several species from generation 0, both at other sensor radii);
# ES-HyperNEAT beside HyperNEAT;
# the direct encoding (cmaes) at the HyperGP runs' env-step budget, 9 900 000 steps =
# (50 + 49 × 100 evaluations) × 2 000 steps; PPO at half of it (3 seeds), which kept the study
# within 90 minutes on 2 cores before the four-start settings; the same three algorithms trained
# at a 7 × 15 sensor grid; and the resolution experiment. HyperGP (mutation only) and HyperNEAT
# are also trained from four start poses around the loop (`paper-starts` poses 11-14, one per
# episode, fitness averaged), and every run's best controller is measured from ten others
# (`behaviour`).
name: paper
env: ViVAE-Road-v0
env_kwargs: {scenario: paper, fitness_scale: road_speed, max_episode_steps: 2000}
seeds: 10
target: 0.83
milestones: [0.86]   # past the scripted loop driver's 0.82 (benchmarks/paper_calibration.py)
compare_at: 4950000   # every setting at PPO's budget
# the pairs docs/results.md compares, each tested in the report (a run never reaching a level
# ranks last); not part of the study's identity, so adding a pair only rewrites the report
compare:
  - [hypergp-mutation, hyperneat]           # the paper's headline
  - [hypergp-mutation, hypergp-crossover]   # mutation only against crossover
  - [hyperneat, hyperneat-dynamic]          # Table 1's threshold against 8 species
  - [hyperneat, hyperneat-delta1]           # and against a small fixed one
  - [hypergp-mutation, random-hypergp]      # does HyperGP search, or only start well?
  - [hyperneat, random-hyperneat]           # and HyperNEAT?
  - [random-hypergp, random-hyperneat]      # the two initializers alone
  - [hypergp-offspring50, hyperneat]        # the head-to-head under each unstated detail
  - [hypergp-pop100, hyperneat]
  - [hypergp-tanh, hyperneat]
  - [hypergp-mutation, hypergp-offspring50]   # and does each detail matter to HyperGP?
  - [hypergp-mutation, hypergp-pop100]
  - [hypergp-mutation, hypergp-tanh]
  - [hypergp-mutation, hyperneat-dynamic]
  - [hypergp-mutation, hyperneat-delta1]
  - [hypergp-radii-10-30, hyperneat-radii-10-30]   # both at the other sensor radii
  - [hypergp-mutation, hypergp-radii-10-30]        # do the radii matter to each?
  - [hyperneat, hyperneat-radii-10-30]
  - [hyperneat, eshyperneat]                # ES-HyperNEAT places the hidden neurons
  - [hypergp-mutation, eshyperneat]
  - [hyperneat, cmaes]                      # the direct-encoding baseline
  - [hypergp-mutation, cmaes]
  - [cmaes, ppo]                            # the two baselines
  - [hypergp-mutation, hypergp-mutation-7x15]   # trained at 3 × 5 against at 7 × 15
  - [hyperneat, hyperneat-7x15]
  - [cmaes, cmaes-7x15]
  - [hypergp-mutation-7x15, hyperneat-7x15]   # the head-to-head at 7 × 15
  - [hypergp-mutation-4starts, hyperneat-4starts]   # trained from four starts
# the primary endpoint and the test family (issue 30): declared after the runs, from the
# question docs/results.md asks (the report says so: study.json's first session had none), so
# a summary of what survives Holm's correction, not a pre-registration. Env steps to 0.83
# compare every setting (generations do not: CMA-ES's hold 20 evaluations, random search's 50);
# the family is the head-to-head, the head-to-head under each unstated detail, each algorithm
# against random search from its own initializer, and both against the direct encoding. The
# four-start pair is left out: its fitness is a mean over four starts, and no run reaches 0.83
primary: {measure: env_steps, level: 0.83}
family:
  - [hypergp-mutation, hyperneat]
  - [hypergp-offspring50, hyperneat]
  - [hypergp-pop100, hyperneat]
  - [hypergp-tanh, hyperneat]
  - [hypergp-mutation, hyperneat-dynamic]
  - [hypergp-mutation, hyperneat-delta1]
  - [hypergp-radii-10-30, hyperneat-radii-10-30]
  - [hypergp-mutation-7x15, hyperneat-7x15]
  - [hypergp-mutation, random-hypergp]
  - [hyperneat, random-hyperneat]
  - [hyperneat, cmaes]
  - [hypergp-mutation, cmaes]
# what the best controllers do (hyper_trainers/study/behaviour.py): the share of steps on road,
# the laps along the loop's centre line, and the fitness from the ten start poses 1-10 of
# `paper-starts` (the paper arena with more poses on its loop); the scripted route driver goes
# round the blocks on their inner side. Not part of the study's identity: it only reads runs.
behaviour:
  scenario: paper-starts
  centre_line: [[570, 340], [570, 70], [140, 70], [140, 340]]   # 1400 px, counter-clockwise
  starts: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
  route: [[570, 340], [570, 70], [140, 70], [182, 122], [204, 165], [208, 200], [208, 238],
          [150, 264], [140, 340]]
  pictures: [0, 7]   # the paper's start, and the one across the loop (the left road, down it)
quick: {seeds: 2}
description: >
  The paper's question on the paper's task (the `paper` scenario, modelled on the original
  ViVAE's arena2, 2000 steps, fitness as a fraction of the cruising speed on road): HyperGP with
  mutation only against HyperNEAT (Table 1), 30 seeds each; HyperGP with crossover; random
  search from each one's initializer, to tell searching from starting well; the details the
  paper leaves unstated varied (HyperGP's offspring, population and output squashing, HyperNEAT
  with several species from generation 0, both at other sensor radii); ES-HyperNEAT; the
  direct-encoding and PPO baselines; the same algorithms trained from scratch at a 7 × 15 sensor
  grid, and the 3 × 5 genotypes evaluated unchanged at finer grids. HyperGP and HyperNEAT are
  also trained from four start poses around the loop, and every run's best controller is driven
  from ten others. 10 seeds a setting unless its row says otherwise.
settings:
  - name: hypergp-mutation
    label: HyperGP, mutation only
    algorithm: {name: hypergp, mutation_probability: 1.0, recombination_probability: 0.0}
    generations: 50
    seeds: 30   # the head-to-head: 30 seeds
    paper: {median_generation: 20, reached: "10/10, inferred", mean_final: 0.875}   # the paper states no reach count: inferred from its figures
    quick: {generations: 6}
  - name: hypergp-crossover
    label: HyperGP, crossover 0.75 / mutation 0.25
    algorithm: {name: hypergp, mutation_probability: 0.25, recombination_probability: 0.75}
    generations: 50
    paper: {median_generation: slower, reached: 7/10, mean_final: 0.82}
    quick: {generations: 6}
  - name: hyperneat
    label: HyperNEAT (Table 1)
    algorithm: {name: hyperneat}
    generations: 300
    seeds: 30
    paper: {median_generation: 92}
    quick: {generations: 8}
  - name: hyperneat-dynamic
    # δ_t = 0.95 gives 7–9 species in generation 0 on this task (measured: 1.0 → 6–7, 0.9 →
    # 11–14; Table 1's 3.0 → 1); a dynamic δ_t that started at 3.0 and moved 0.3 a generation
    # could not differ from Table 1's before the milestones. The species do not stay at 8:
    # 20-85 by generation 5 (quick runs), since each species keeps the genome nearest its
    # representative whatever δ_t (as in neat-python) and ends only by stagnation (15
    # generations); a step of 0.3 or 1.0 changes that little (measured: 62 and 28 at most)
    label: HyperNEAT, dynamic threshold from 8 species in generation 0
    algorithm: {name: hyperneat, compatibility_threshold: 0.95, target_species: 8, threshold_step: 0.05, min_threshold: 0.1}
    generations: 300
    quick: {generations: 8}
  - name: hyperneat-delta1
    # 6 species in generation 0 (measured), then tens, as with the dynamic δ_t
    label: HyperNEAT, fixed δ_t = 1.0 (6 species in generation 0)
    algorithm: {name: hyperneat, compatibility_threshold: 1.0}
    generations: 300
    quick: {generations: 2, seeds: 1}
  - name: eshyperneat
    label: ES-HyperNEAT (hidden neurons placed by the CPPN)
    algorithm: {name: eshyperneat}
    # 100 generations: a generation costs about 2.6 s here against HyperNEAT's 0.3 (decoding,
    # and the hidden neurons' network), and the milestones and the equal-budget best (4.95 M
    # env steps, generation 24) all fall within them
    generations: 100
    quick: {generations: 2, seeds: 1}
  - name: random-hypergp
    label: random search, HyperGP's initializer
    algorithm: {name: random, initializer: hypergp}
    env_steps: 9900000
    quick: {env_steps: 200000, seeds: 1}
  - name: random-hyperneat
    label: random search, HyperNEAT's initializer
    algorithm: {name: random, initializer: hyperneat}
    env_steps: 9900000
    quick: {env_steps: 200000, seeds: 1}
  - name: hypergp-offspring50
    label: HyperGP, mutation only, 50 offspring a generation
    algorithm: {name: hypergp, mutation_probability: 1.0, recombination_probability: 0.0, offspring: 50}
    generations: 100   # the same evaluations as 50 generations of 100 offspring
    quick: {generations: 2, seeds: 1}
  - name: hypergp-pop100
    label: HyperGP, mutation only, population 100
    algorithm: {name: hypergp, mutation_probability: 1.0, recombination_probability: 0.0, pop_size: 100}
    generations: 50
    quick: {generations: 2, seeds: 1}
  - name: hypergp-tanh
    label: HyperGP, mutation only, outputs squashed by tanh
    algorithm: {name: hypergp, mutation_probability: 1.0, recombination_probability: 0.0}
    set: {substrate.weight_squash: tanh}
    generations: 50
    quick: {generations: 2, seeds: 1}
  - name: hypergp-radii-10-30
    # the calibration's other decisive detail: with the sensor rings at 10-30 px instead of
    # 15-45, HyperGP's median first generation at 0.83 fell from 6 to 3 (5 seeds); HyperNEAT
    # sees the same sensors, so both run there
    label: HyperGP, mutation only, sensor rings 10-30 px
    algorithm: {name: hypergp, mutation_probability: 1.0, recombination_probability: 0.0}
    env_kwargs: {sensor_radii: [10, 30]}
    generations: 50
    quick: {generations: 2, seeds: 1}
  - name: hyperneat-radii-10-30
    label: HyperNEAT (Table 1), sensor rings 10-30 px
    algorithm: {name: hyperneat}
    env_kwargs: {sensor_radii: [10, 30]}
    generations: 300
    quick: {generations: 2, seeds: 1}
  - name: hypergp-mutation-4starts
    label: HyperGP, mutation only, 4 starts
    # four episodes per individual, one from each of paper-starts' poses 11-14 (the episode's
    # seed picks the pose, so every individual drives each once); fitness their mean
    algorithm: {name: hypergp, mutation_probability: 1.0, recombination_probability: 0.0}
    env_kwargs: {scenario: paper-starts, start: [11, 12, 13, 14]}
    set: {env.episodes: 4}
    generations: 50
    quick: {generations: 3, seeds: 1}
  - name: hyperneat-4starts
    label: HyperNEAT (Table 1), 4 starts
    algorithm: {name: hyperneat}
    env_kwargs: {scenario: paper-starts, start: [11, 12, 13, 14]}
    set: {env.episodes: 4}
    generations: 100   # four episodes an individual: 100 generations cost Table 1's 400
    quick: {generations: 3, seeds: 1}
  - name: cmaes
    label: CMA-ES, direct encoding
    algorithm: {name: cmaes}
    env_steps: 9900000
    quick: {env_steps: 600000}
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
    quick: {generations: 6, seeds: 1}
  - name: hyperneat-7x15
    label: HyperNEAT, 7 × 15 sensors
    algorithm: {name: hyperneat}
    env_kwargs: {sensor_grid: [7, 15]}
    generations: 300
    seeds: 5
    quick: {generations: 8, seeds: 1}
  - name: cmaes-7x15
    label: CMA-ES, 7 × 15 sensors
    algorithm: {name: cmaes}
    env_kwargs: {sensor_grid: [7, 15]}
    env_steps: 9900000
    seeds: 5
    quick: {env_steps: 600000, seeds: 1}
transfer:
  settings: [hypergp-mutation, hypergp-crossover, hyperneat]
  grids: [[3, 5], [5, 9], [7, 15], [11, 21]]
  trained: [hypergp-mutation-7x15, hyperneat-7x15, cmaes-7x15]
  direct: cmaes

# The Slurm demo's sweep (results/sweep_slurm/run.sh): four short runs of the T-junction (3 s of frames each),
# two latencies drawn at random with the sweep's seed x two scenario seeds.
base: ../../scenarios/t-junction.yaml
set: {duration: 11, warmup: 8, perception.model: oracle-extrapolated}
seed: 3
random:
  n: 2
  axes:
    communication.latency: {uniform: [0.0, 0.2], decimals: 3}
seeds: [1, 2]

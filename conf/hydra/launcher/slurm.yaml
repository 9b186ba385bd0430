# SLURM preset for sweeps on a cluster: `python train.py -m hydra/launcher=slurm ...` (needs the
# `sweep` extra). Each job of the sweep becomes one SLURM job (an array job per sweep); every key of
# Hydra's submitit_slurm launcher can be set here or on the command line, for example
#   python train.py -m hydra/launcher=slurm hydra.launcher.partition=cpu \
#     hydra.launcher.timeout_min=120 hydra.launcher.cpus_per_task=8 population=256 seed=0,256,512
# The keys a user usually sets:
defaults:
  - submitit_slurm

partition: null          # SLURM partition (-p); null: the cluster's default
timeout_min: 60          # time limit of each job, minutes (--time)
cpus_per_task: 4         # CPU cores of each job (--cpus-per-task); set threads= to match
gpus_per_node: 0         # GPUs of each job (--gpus-per-node); with device=cuda
mem_gb: 8                # memory of each job, GB (--mem)
array_parallelism: 64    # at most this many jobs of the sweep run at once
account: null            # SLURM account (-A), where the cluster needs one
qos: null                # quality of service (--qos)
name: torch_ctrl         # job name
submitit_folder: ${hydra.sweep.dir}/.submitit/%j   # submitit's logs and pickles, per job

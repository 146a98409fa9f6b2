# Parameter sweeps over logs, run locally or as a Slurm job array (sbatch/squeue/scancel are
# called as programs; nothing of Slurm is linked).
omni_add_library(batch
  SOURCES
    src/collect.cc
    src/process.cc
    src/runner.cc
    src/sweep.cc
  PUBLIC_DEPS omni::core
  PRIVATE_DEPS omni::vio omni::depth omni::evaluation nlohmann_json::nlohmann_json)

# Hydra's basic sweeper (same keys: params, max_batch_size) whose check of the sweep before launching
# composes one config per combination of config-group choices instead of one per job
# (pipelines/hydra_plugins/qpp_sweeper). conf/config.yaml selects it; hydra/sweeper=basic restores Hydra's.
_target_: hydra_plugins.qpp_sweeper.QppSweeper
max_batch_size: null
params: null
